// Analytic inverse kinematics: round trips, Table 2's teach points inside Table 1, aliases, and
// clear error codes (never NaN).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <random>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/ik.hpp"
#include "ffdrive/robot/kinematics.hpp"

namespace {

using ffdrive::JointVec;
using ffdrive::Mat3;
using ffdrive::Vec3;
using namespace ffdrive::robot;

constexpr double kDeg = detail::kDeg;

double rotation_error(const Mat3<double>& a, const Mat3<double>& b) {
  return Eigen::AngleAxisd(Mat3<double>(a.transpose() * b)).angle();
}

double wrap(double a) {
  return std::remainder(a, 2.0 * ik_detail::kPi);
}

// theta3, theta5 and the wrist-centre distance from the J1 axis, to keep samples away from the
// three singularities (where the joint angles are ill-conditioned by nature).
bool well_conditioned(const Description& d, const JointVec<double>& q) {
  std::array<Pose<double>, 6> f;
  forward_kinematics(d, q, &f);
  const double rho = std::hypot(f[3].p.x(), f[3].p.y());
  const double t3 = q(2) + d.dh[2].offset_rad;
  const double t5 = q(4) + d.dh[4].offset_rad;
  return rho > 0.01 && std::abs(std::cos(t3)) > std::sin(1.0 * kDeg) &&
         std::abs(std::sin(t5)) > std::sin(1.0 * kDeg);
}

JointVec<double> random_q(const Description& d, std::mt19937_64& gen) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  JointVec<double> q;
  for (int i = 0; i < 6; ++i) {
    q(i) = d.q_min_rad(i) + u(gen) * (d.q_max_rad(i) - d.q_min_rad(i));
  }
  return q;
}

TEST(RobotIk, RoundTripOn10000RandomReachablePoses) {
  const Description& d = nominal();
  const KinematicModel<double> km = make_kinematic_model<double>(d);
  std::mt19937_64 gen(12345);
  double max_q = 0.0, max_p = 0.0, max_r = 0.0, max_all_p = 0.0, max_all_r = 0.0;
  int n_done = 0, n_all = 0;
  while (n_done < 10000) {
    const JointVec<double> q = random_q(d, gen);
    if (!well_conditioned(d, q)) {
      continue;
    }
    const Pose<double> pose = forward_kinematics(km, q);
    // Nearest to the generating configuration: must be that configuration.
    JointVec<double> qn;
    ASSERT_EQ(ik_nearest(d, pose, q, qn), IkStatus::kOk);
    max_q = std::max(max_q, (qn - q).cwiseAbs().maxCoeff());
    const Pose<double> back = forward_kinematics(km, qn);
    max_p = std::max(max_p, (back.p - pose.p).norm());
    max_r = std::max(max_r, rotation_error(back.R, pose.R));
    // Every solution ik_all returns reproduces the pose, lies inside Table 1, and one of them
    // is the generating configuration up to 2 pi aliases.
    std::array<JointVec<double>, 8> all;
    int n = 0;
    ASSERT_EQ(ik_all(d, pose, all, n), IkStatus::kOk);
    bool found = false;
    for (int k = 0; k < n; ++k) {
      const JointVec<double>& s = all[static_cast<std::size_t>(k)];
      const Pose<double> t = forward_kinematics(km, s);
      max_all_p = std::max(max_all_p, (t.p - pose.p).norm());
      max_all_r = std::max(max_all_r, rotation_error(t.R, pose.R));
      for (int i = 0; i < 6; ++i) {
        ASSERT_GE(s(i), d.q_min_rad(i));
        ASSERT_LE(s(i), d.q_max_rad(i));
      }
      double dq = 0.0;
      for (int i = 0; i < 6; ++i) {
        dq = std::max(dq, std::abs(wrap(s(i) - q(i))));
      }
      found = found || dq < 1e-9;
    }
    EXPECT_TRUE(found);
    n_all += n;
    ++n_done;
  }
  std::printf(
      "IK round trip, 10000 poses: |dq| %.3g rad, |dp| %.3g m, |dR| %.3g rad; "
      "all %d solutions: |dp| %.3g m, |dR| %.3g rad\n",
      max_q, max_p, max_r, n_all, max_all_p, max_all_r);
  EXPECT_LE(max_q, 1e-9);
  EXPECT_LE(max_p, 1e-9);
  EXPECT_LE(max_r, 1e-9);
  EXPECT_LE(max_all_p, 1e-9);
  EXPECT_LE(max_all_r, 1e-9);
}

struct TeachPoint {
  const char* name;
  double x_mm, y_mm, z_mm, a_deg, b_deg, c_deg;
};
// Table 2 of the paper (also host_sim/data/gate_points.csv, docs/trajectory.md).
constexpr TeachPoint kTable2[] = {{"p3", 264.31, 285.5, -54.50, 73.09, -8.18, 176.7},
                                  {"p5", 385.91, -49.44, -54.54, 18.59, -8.17, 176.7},
                                  {"p7", 186.82, 187.9, 260.6, 79.76, -33.61, 156.6},
                                  {"p8", 256.53, -93.1, 258.47, 14.42, -33.15, 156.9}};

TEST(RobotIk, Table2TeachPointsSolvedInsideTable1WithMargin) {
  const Description& d = nominal();
  for (const TeachPoint& p : kTable2) {
    const Pose<double> pose = teach_pose(p.x_mm, p.y_mm, p.z_mm, p.a_deg, p.b_deg, p.c_deg);
    std::array<JointVec<double>, 8> all;
    int n = 0;
    ASSERT_EQ(ik_all(d, pose, all, n), IkStatus::kOk) << p.name;
    ASSERT_GE(n, 1);
    double best_margin = -1e9;
    for (int k = 0; k < n; ++k) {
      const JointVec<double>& q = all[static_cast<std::size_t>(k)];
      double margin = 1e9;
      for (int i = 0; i < 6; ++i) {
        margin = std::min({margin, q(i) - d.q_min_rad(i), d.q_max_rad(i) - q(i)});
      }
      std::printf("%s solution %d (deg): %8.3f %8.3f %8.3f %8.3f %8.3f %8.3f  margin %.1f deg\n",
                  p.name, k, q(0) / kDeg, q(1) / kDeg, q(2) / kDeg, q(3) / kDeg, q(4) / kDeg,
                  q(5) / kDeg, margin / kDeg);
      best_margin = std::max(best_margin, margin);
      const Pose<double> back = forward_kinematics(d, q);
      EXPECT_LE((back.p - pose.p).norm(), 1e-12);
      EXPECT_LE(rotation_error(back.R, pose.R), 1e-12);
    }
    // The solution the planner uses keeps a clear margin to every Table 1 limit
    // (docs/robot-model.md, reachability argument); the wrist-flipped one has J4 near 180 deg.
    EXPECT_GT(best_margin, 40.0 * kDeg) << p.name;
  }
}

TEST(RobotIk, EulerConventionRoundTrip) {
  std::mt19937_64 gen(8);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int n = 0; n < 1000; ++n) {
    const double a = 3.1 * u(gen), b = 1.5 * u(gen), c = 3.1 * u(gen);
    double a2 = 0, b2 = 0, c2 = 0;
    rotation_to_euler(euler_to_rotation(a, b, c), a2, b2, c2);
    EXPECT_NEAR(a2, a, 1e-12);
    EXPECT_NEAR(b2, b, 1e-12);
    EXPECT_NEAR(c2, c, 1e-12);
  }
  // Table 2's gamma near 180 deg means the tool axis points down.
  const Pose<double> p3 = teach_pose(264.31, 285.5, -54.50, 73.09, -8.18, 176.7);
  EXPECT_LT(p3.R(2, 2), -0.98);
}

TEST(RobotIk, NearestPicksTheAliasOfJ6AndJ4) {
  const Description& d = nominal();
  JointVec<double> q;
  q << 0.2, 0.4, 2.4, 0.3, 0.8, 350.0 * kDeg;
  const Pose<double> pose = forward_kinematics(d, q);
  JointVec<double> near = q, out;
  ASSERT_EQ(ik_nearest(d, pose, near, out), IkStatus::kOk);
  EXPECT_NEAR(out(5), 350.0 * kDeg, 1e-9);
  near(5) = 0.0;
  ASSERT_EQ(ik_nearest(d, pose, near, out), IkStatus::kOk);
  EXPECT_NEAR(out(5), -10.0 * kDeg, 1e-9);
  // J4 at 182 deg has its alias -178 deg inside +-185 deg too.
  q(3) = 182.0 * kDeg;
  q(5) = 0.1;
  const Pose<double> pose4 = forward_kinematics(d, q);
  ASSERT_EQ(ik_nearest(d, pose4, q, out), IkStatus::kOk);
  EXPECT_NEAR(out(3), 182.0 * kDeg, 1e-9);
  JointVec<double> near4 = q;
  near4(3) = -170.0 * kDeg;
  ASSERT_EQ(ik_nearest(d, pose4, near4, out), IkStatus::kOk);
  EXPECT_NEAR(out(3), -178.0 * kDeg, 1e-9);
}

TEST(RobotIk, ErrorCodesForUnreachableSingularAndOutOfLimits) {
  const Description& d = nominal();
  std::array<JointVec<double>, 8> all;
  int n = 7;
  JointVec<double> out = JointVec<double>::Constant(42.0);
  const JointVec<double> untouched = out;
  // Beyond the 0.5 m reach of the wrist centre.
  const Pose<double> far{euler_to_rotation(0.0, 0.0, ik_detail::kPi), Vec3<double>(0.7, 0.0, 0.3)};
  EXPECT_EQ(ik_all(d, far, all, n), IkStatus::kUnreachable);
  EXPECT_EQ(n, 0);
  EXPECT_EQ(ik_nearest(d, far, JointVec<double>::Zero(), out), IkStatus::kUnreachable);
  EXPECT_EQ(out, untouched);
  // Wrist centre on the J1 axis (shoulder singularity).
  JointVec<double> q;
  // Upper arm leaning back 30 deg, elbow bent 60 deg forward: the wrist centre is on the axis.
  q << 0.3, -30.0 * kDeg, 150.0 * kDeg, 0.0, 0.5, 0.0;
  std::array<Pose<double>, 6> f;
  Pose<double> pose = forward_kinematics(d, q, &f);
  ASSERT_LT(std::hypot(f[3].p.x(), f[3].p.y()), 1e-12);
  EXPECT_EQ(ik_all(d, pose, all, n), IkStatus::kSingular);
  // Straight wrist (J5 = 0).
  q << 0.3, 0.4, 2.0, 0.5, 0.0, 0.2;
  pose = forward_kinematics(d, q);
  EXPECT_EQ(ik_nearest(d, pose, q, out), IkStatus::kSingular);
  // Straight elbow (q3 = 90 deg): on the boundary of the workspace.
  q << 0.3, 0.4, 90.0 * kDeg, 0.5, 0.7, 0.2;
  pose = forward_kinematics(d, q);
  EXPECT_EQ(ik_all(d, pose, all, n), IkStatus::kSingular);
  // Reachable but outside the limits: narrow J1 to +-10 deg and ask for q1 = 90 deg.
  Description narrow = d;
  narrow.q_min_rad(0) = -10.0 * kDeg;
  narrow.q_max_rad(0) = 10.0 * kDeg;
  q << 90.0 * kDeg, 0.4, 2.0, 0.5, 0.7, 0.2;
  pose = forward_kinematics(d, q);
  EXPECT_EQ(ik_all(d, pose, all, n), IkStatus::kOk);
  EXPECT_EQ(ik_all(narrow, pose, all, n), IkStatus::kOutOfLimits);
  EXPECT_EQ(n, 0);
  EXPECT_EQ(ik_nearest(narrow, pose, q, out), IkStatus::kOutOfLimits);
  EXPECT_EQ(out, untouched);
}

TEST(RobotIk, NeverNaNOnArbitraryPoses) {
  const Description& d = nominal();
  std::mt19937_64 gen(77);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  int ok = 0, err = 0;
  for (int s = 0; s < 20000; ++s) {
    const Vec3<double> p(0.8 * u(gen), 0.8 * u(gen), 0.8 * u(gen));
    const Mat3<double> r =
        Eigen::Quaterniond(u(gen), u(gen), u(gen), u(gen)).normalized().toRotationMatrix();
    JointVec<double> out = JointVec<double>::Zero();
    const IkStatus st = ik_nearest(d, Pose<double>{r, p}, JointVec<double>::Zero(), out);
    ASSERT_TRUE(out.allFinite());
    if (st == IkStatus::kOk) {
      ++ok;
      EXPECT_LE((forward_kinematics(d, out).p - p).norm(), 1e-9);
    } else {
      ++err;
    }
  }
  EXPECT_GT(ok, 1000);
  EXPECT_GT(err, 1000);
}

}  // namespace
