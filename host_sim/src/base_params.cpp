// Base parameters by column-pivoted QR over random states (see
// base_params.hpp).
#include "ffdrive/sim/base_params.hpp"

#include <Eigen/QR>
#include <cmath>
#include <cstdio>
#include <random>

namespace ffdrive::sim {

namespace {

// Pivots below this fraction of the largest are structural zeros: with exact
// regressors the dependent columns fall to ~1e-15 while the weakest true base
// column stays far above 1e-8.
constexpr double kRankTolerance = 1e-8;
// Entries of K this small are rounding noise of exact combinations (printing
// only keeps them).
constexpr double kCombinationZero = 1e-10;

}  // namespace

BaseParams compute_base_params(const robot::Description& desc, int num_samples,
                               std::uint64_t seed) {
  const robot::RneaModel<double> model = robot::make_rnea_model<double>(desc);
  robot::RneaData<double> data;
  std::mt19937_64 gen(seed);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  constexpr int kN = static_cast<int>(kNumJoints);
  Eigen::MatrixXd w(kN * num_samples, robot::kNumStdParams);
  robot::Regressor<double> y;
  for (int s = 0; s < num_samples; ++s) {
    JointVec<double> q, qd, qdd;
    for (int i = 0; i < kN; ++i) {
      const double u = 0.5 * (unit(gen) + 1.0);
      q(i) = desc.q_min_rad(i) + u * (desc.q_max_rad(i) - desc.q_min_rad(i));
      qd(i) = 3.0 * unit(gen);
      qdd(i) = 30.0 * unit(gen);
    }
    robot::regressor(model, data, q, qd, qdd, y);
    w.middleRows(kN * s, kN) = y;
  }
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(w);
  const Eigen::MatrixXd r =
      qr.matrixR().topRows(robot::kNumStdParams).triangularView<Eigen::Upper>();
  const double r_max = std::abs(r(0, 0));
  int rank = 0;
  while (rank < robot::kNumStdParams && std::abs(r(rank, rank)) > kRankTolerance * r_max) {
    ++rank;
  }
  BaseParams bp;
  bp.num_base = rank;
  bp.rank_tolerance = kRankTolerance;
  bp.smallest_kept_pivot = rank > 0 ? std::abs(r(rank - 1, rank - 1)) / r_max : 0.0;
  bp.largest_dropped_pivot = rank < robot::kNumStdParams ? std::abs(r(rank, rank)) / r_max : 0.0;
  const auto& perm = qr.colsPermutation().indices();
  for (int k = 0; k < robot::kNumStdParams; ++k) {
    (k < rank ? bp.base_columns : bp.dependent_columns).push_back(perm(k));
  }
  const int nd = robot::kNumStdParams - rank;
  const Eigen::MatrixXd r11 = r.topLeftCorner(rank, rank);
  const Eigen::MatrixXd r12 = r.topRightCorner(rank, nd);
  bp.combination = r11.triangularView<Eigen::Upper>().solve(r12);
  bp.combination =
      bp.combination.unaryExpr([](double v) { return std::abs(v) < kCombinationZero ? 0.0 : v; });
  return bp;
}

Eigen::VectorXd to_base(const BaseParams& bp, const robot::StdParams& pi) {
  Eigen::VectorXd beta(bp.num_base);
  for (int k = 0; k < bp.num_base; ++k) {
    beta(k) = pi(bp.base_columns[static_cast<std::size_t>(k)]);
  }
  for (std::size_t c = 0; c < bp.dependent_columns.size(); ++c) {
    beta += bp.combination.col(static_cast<Eigen::Index>(c)) * pi(bp.dependent_columns[c]);
  }
  return beta;
}

robot::StdParams from_base(const BaseParams& bp, const Eigen::VectorXd& beta) {
  robot::StdParams pi = robot::StdParams::Zero();
  for (int k = 0; k < bp.num_base; ++k) {
    pi(bp.base_columns[static_cast<std::size_t>(k)]) = beta(k);
  }
  return pi;
}

Eigen::MatrixXd base_regressor(const BaseParams& bp, const robot::Regressor<double>& y) {
  Eigen::MatrixXd yb(y.rows(), bp.num_base);
  for (int k = 0; k < bp.num_base; ++k) {
    yb.col(k) = y.col(bp.base_columns[static_cast<std::size_t>(k)]);
  }
  return yb;
}

std::string param_name(int index) {
  const int joint = index / robot::kParamsPerJoint + 1;
  const int k = index % robot::kParamsPerJoint;
  return std::string(robot::kStdParamNames[static_cast<std::size_t>(k)]) + std::to_string(joint);
}

std::string describe(const BaseParams& bp) {
  std::string out;
  char buf[64];
  for (int k = 0; k < bp.num_base; ++k) {
    out += "beta" + std::to_string(k + 1) + " = " +
           param_name(bp.base_columns[static_cast<std::size_t>(k)]);
    for (std::size_t c = 0; c < bp.dependent_columns.size(); ++c) {
      const double v = bp.combination(k, static_cast<Eigen::Index>(c));
      if (v != 0.0) {
        std::snprintf(buf, sizeof(buf), " %+.6g %s", v,
                      param_name(bp.dependent_columns[c]).c_str());
        out += buf;
      }
    }
    out += "\n";
  }
  return out;
}

}  // namespace ffdrive::sim
