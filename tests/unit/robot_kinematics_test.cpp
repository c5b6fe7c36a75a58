// Forward kinematics and Jacobian of the arm, checked against Simbody's body frames and against
// finite differences.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <random>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/kinematics.hpp"
#include "ffdrive/sim/rigid_model.hpp"

namespace {

using ffdrive::JointVec;
using ffdrive::Mat3;
using ffdrive::Vec3;
using namespace ffdrive::robot;

JointVec<double> random_q(const Description& d, std::mt19937_64& gen) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  JointVec<double> q;
  for (int i = 0; i < 6; ++i) {
    q(i) = d.q_min_rad(i) + u(gen) * (d.q_max_rad(i) - d.q_min_rad(i));
  }
  return q;
}

TEST(RobotKinematics, LinkFramesMatchSimbodyWithin1e12m) {
  const Description& d = nominal();
  ffdrive::sim::RigidModel sim(d);
  std::mt19937_64 gen(7);
  double max_p = 0.0, max_r = 0.0;
  for (int s = 0; s < 1000; ++s) {
    const JointVec<double> q = random_q(d, gen);
    std::array<Pose<double>, 6> frames;
    forward_kinematics(d, q, &frames);
    const auto ref = sim.body_frames(q);
    for (int i = 0; i < 6; ++i) {
      max_p = std::max(max_p, (frames[i].p - ref[i].p).cwiseAbs().maxCoeff());
      max_r = std::max(max_r, (frames[i].R - ref[i].R).cwiseAbs().maxCoeff());
    }
  }
  std::printf("FK vs Simbody: max position error %.3g m, max rotation entry error %.3g\n", max_p,
              max_r);
  EXPECT_LE(max_p, 1e-12);
  EXPECT_LE(max_r, 1e-12);
}

TEST(RobotKinematics, ZeroPoseGeometry) {
  // Joint zero of description.hpp: q2 = 0 is the upper arm vertical and q3 = 90 deg the
  // straight elbow, so the wrist centre is 0.5 m straight above the shoulder.
  const Description& d = nominal();
  JointVec<double> q = JointVec<double>::Zero();
  q(2) = 90.0 * detail::kDeg;
  std::array<Pose<double>, 6> frames;
  const Pose<double> tool = forward_kinematics(d, q, &frames);
  EXPECT_NEAR((frames[3].p - Vec3<double>(0.0, 0.0, 0.5)).norm(), 0.0, 1e-15);
  const double reach = 0.5 + d.dh[5].d_m + d.tool_m;
  EXPECT_NEAR((tool.p - Vec3<double>(0.0, 0.0, reach)).norm(), 0.0, 1e-15);
  // Bending the elbow forward (q3 > 90 deg) moves the wrist to +x.
  q(2) = 180.0 * detail::kDeg;
  forward_kinematics(d, q, &frames);
  EXPECT_NEAR((frames[3].p - Vec3<double>(0.25, 0.0, 0.25)).norm(), 0.0, 1e-15);
}

TEST(RobotKinematics, JacobianMatchesFiniteDifferences) {
  const Description& d = nominal();
  const KinematicModel<double> km = make_kinematic_model<double>(d);
  std::mt19937_64 gen(11);
  double max_err = 0.0;
  constexpr double h = 1e-6;
  for (int s = 0; s < 200; ++s) {
    const JointVec<double> q = random_q(d, gen);
    const Jacobian<double> j = jacobian(km, q);
    const Pose<double> t0 = forward_kinematics(km, q);
    for (int c = 0; c < 6; ++c) {
      JointVec<double> qp = q, qm = q;
      qp(c) += h;
      qm(c) -= h;
      const Pose<double> tp = forward_kinematics(km, qp);
      const Pose<double> tm = forward_kinematics(km, qm);
      const Vec3<double> v = (tp.p - tm.p) / (2.0 * h);
      // Angular velocity from dR/dq R^T = [w]x.
      const Mat3<double> w = (tp.R - tm.R) / (2.0 * h) * t0.R.transpose();
      const Vec3<double> om(w(2, 1), w(0, 2), w(1, 0));
      max_err = std::max(max_err, (j.block<3, 1>(0, c) - v).cwiseAbs().maxCoeff());
      max_err = std::max(max_err, (j.block<3, 1>(3, c) - om).cwiseAbs().maxCoeff());
    }
  }
  std::printf("Jacobian vs central differences: max error %.3g\n", max_err);
  // Central differences with h = 1e-6 on O(1) functions: truncation ~1e-13, rounding ~1e-10.
  EXPECT_LE(max_err, 1e-8);
}

TEST(RobotKinematics, FloatMatchesDouble) {
  const Description& d = nominal();
  const KinematicModel<float> kf = make_kinematic_model<float>(d);
  std::mt19937_64 gen(3);
  double max_err = 0.0;
  for (int s = 0; s < 200; ++s) {
    const JointVec<double> q = random_q(d, gen);
    const Pose<float> tf = forward_kinematics(kf, JointVec<float>(q.cast<float>()));
    const Pose<double> td = forward_kinematics(d, q);
    max_err = std::max(max_err, (tf.p.cast<double>() - td.p).cwiseAbs().maxCoeff());
  }
  EXPECT_LE(max_err, 2e-6);  // float rounding of ~0.6 m sums of products: a few ulp
}

}  // namespace
