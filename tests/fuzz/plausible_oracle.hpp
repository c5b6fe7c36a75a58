#pragma once
// An independent statement of the parameter file's plausibility rules (docs/identification.md
// §6), for the tests and the fuzz harness: the loader tests with minors and an LDLᵀ
// (params/param_file.hpp), this oracle with Eigen's eigen solver and LU determinants. Returns the
// first rule the set breaks, in the loader's order (link by link: mass, COM, inertia, triangle,
// rotor inertia, friction; then M(q) on the check poses), kOk when none. Its tolerances are
// rounding allowances only (relative 1e-9 of the quantity compared), so "kOk from the loader" and
// "kOk from the oracle" may differ only for sets within rounding of a bound.

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>

#include "ffdrive/params/param_file.hpp"
#include "ffdrive/robot/rnea.hpp"

namespace ffdrive::test {

struct OracleFigures {
  // Smallest eigenvalue of M(q) over the check poses [kg m²], of I_c over the links.
  double min_mass_matrix_eig_kgm2 = 0.0;
  double min_link_inertia_eig_kgm2 = 0.0;
};

inline params::ParamError oracle_plausibility(const params::ParamSet& set,
                                              OracleFigures* figures = nullptr) {
  using params::ParamError;
  constexpr double kRel = 1e-9;
  double min_ic = 1e300;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const std::size_t b = j * static_cast<std::size_t>(robot::kParamsPerJoint);
    const auto& pi = set.pi;
    const double m = pi[b + robot::kM];
    if (!(m > 0.0))
      return ParamError::kLinkMass;
    const Vec3<double> c =
        Vec3<double>(pi[b + robot::kMX], pi[b + robot::kMY], pi[b + robot::kMZ]) / m;
    if (!(c.norm() <= params::kMaxLinkComDistance_m * (1.0 + kRel)))
      return ParamError::kLinkCom;
    Mat3<double> io;
    io << pi[b + robot::kXX], pi[b + robot::kXY], pi[b + robot::kXZ], pi[b + robot::kXY],
        pi[b + robot::kYY], pi[b + robot::kYZ], pi[b + robot::kXZ], pi[b + robot::kYZ],
        pi[b + robot::kZZ];
    // Parallel-axis theorem backwards: I_c = I_o − m (|c|² 1 − c cᵀ).
    const Mat3<double> ic =
        io - m * (c.squaredNorm() * Mat3<double>::Identity() - c * c.transpose());
    const Eigen::SelfAdjointEigenSolver<Mat3<double>> es(ic, Eigen::EigenvaluesOnly);
    const Vec3<double> ev = es.eigenvalues();  // ascending
    const double scale = std::max(ev.cwiseAbs().maxCoeff(), io.cwiseAbs().maxCoeff());
    if (!(ev(0) > -kRel * scale))
      return ParamError::kLinkInertia;
    if (!(ev(0) + ev(1) - ev(2) >= -kRel * scale))
      return ParamError::kLinkTriangle;
    min_ic = std::min(min_ic, ev(0));
    if (!(pi[b + robot::kIA] >= 0.0))
      return ParamError::kRotorInertia;
    const double fc = pi[b + robot::kFC];
    if (!(fc >= 0.0) || !(pi[b + robot::kFV] >= 0.0) || !(fc + pi[b + robot::kFS] >= 0.0))
      return ParamError::kFriction;
  }
  const auto model = robot::make_rnea_model<double>(robot::nominal(), set.std_params());
  robot::RneaData<double> data;
  double min_m = 1e300;
  for (std::size_t k = 0; k < params::kNumCheckPoses; ++k) {
    JointVec<double> q;
    for (std::size_t j = 0; j < kNumJoints; ++j)
      q(static_cast<Eigen::Index>(j)) = params::kCheckPoses_rad[k][j];
    const JointMat<double> mq = robot::mass_matrix(model, data, q);
    // The LDLᵀ pivots as ratios of leading principal minors, d_k = det M_k / det M_(k-1)
    // (Eigen's LU determinants), each above the loader's bound.
    const double tol = kRel * mq.diagonal().cwiseAbs().maxCoeff();
    double det_prev = 1.0;
    for (Eigen::Index n = 1; n <= mq.rows(); ++n) {
      const double det = Eigen::MatrixXd(mq.topLeftCorner(n, n)).determinant();
      if (!(det_prev > 0.0) || !(det / det_prev > params::kMinMassMatrixPivot_kgm2 - tol))
        return ParamError::kMassMatrix;
      det_prev = det;
    }
    const Eigen::SelfAdjointEigenSolver<JointMat<double>> es(mq, Eigen::EigenvaluesOnly);
    min_m = std::min(min_m, es.eigenvalues()(0));
  }
  if (figures != nullptr) {
    figures->min_mass_matrix_eig_kgm2 = min_m;
    figures->min_link_inertia_eig_kgm2 = min_ic;
  }
  return ParamError::kOk;
}

}  // namespace ffdrive::test
