// Cartesian path sampler (firmware/include/ffdrive/traj/path.hpp): straight lines, slerp in
// step with the path parameter, exact arrival at every taught point, fixed capacity.

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include <Eigen/Geometry>

#include "ffdrive/traj/path.hpp"

namespace {

using ffdrive::Mat3;
using ffdrive::Vec3;
using ffdrive::traj::CartesianPoint;
using ffdrive::traj::LinearMove;
using ffdrive::traj::MoveLimits;
using ffdrive::traj::MoveStatus;
using ffdrive::traj::PathCursor;
using ffdrive::traj::PathPlan;
using ffdrive::traj::PathSample;
using ffdrive::traj::PathStatus;
using ffdrive::traj::Quat;
using ffdrive::traj::quat_from_rotation;
using ffdrive::traj::rotation_from_quat;
using ffdrive::traj::SCurve;
using ffdrive::traj::SCurveLimits;

constexpr double kT = 1e-3;
const MoveLimits<double> kLim{{1.5, 50.0, 2500.0}, 0.1};

Mat3<double> axis_angle(const Vec3<double>& axis, double angle) {
  return Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
}

// Rotation angle between two unit quaternions (atan2 form: accurate near zero, unlike acos).
double quat_angle(const Quat<double>& a, const Quat<double>& b) {
  const Quat<double> bb = a.dot(b) < 0.0 ? Quat<double>(-b) : b;
  return 4.0 * std::atan2((a - bb).norm(), (a + bb).norm());
}

CartesianPoint<double> pose(double x, double y, double z, const Mat3<double>& R) {
  return {Vec3<double>(x, y, z), quat_from_rotation(R)};
}

TEST(TrajPath, QuaternionRoundTripCoversEveryBranch) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (int i = 0; i < 2000; ++i) {
    const Vec3<double> axis(u(rng), u(rng), u(rng) + 1e-3);
    // Include angles near π, where the trace is −1 and the w-branch is ill-conditioned.
    const double angle = i % 4 == 0 ? 3.14159265358979 - 1e-9 * i : 3.14159 * u(rng);
    const Mat3<double> R = axis_angle(axis, angle);
    const Quat<double> q = quat_from_rotation(R);
    EXPECT_NEAR(q.norm(), 1.0, 1e-14);
    EXPECT_LT((rotation_from_quat(q) - R).norm(), 1e-12) << i;
  }
}

TEST(TrajPath, MoveStaysOnTheSegmentAndTurnsInStep) {
  const Mat3<double> R0 = axis_angle(Vec3<double>(0, 0, 1), 0.3);
  const Mat3<double> R1 = axis_angle(Vec3<double>(1, 1, 0), 0.9) * R0;
  const CartesianPoint<double> a = pose(0.25, 0.1, -0.05, R0);
  const CartesianPoint<double> b = pose(0.18, -0.2, 0.26, R1);
  LinearMove<double> m;
  ASSERT_EQ(LinearMove<double>::plan(a, b, kLim, m), MoveStatus::kOk);
  const double total_angle = quat_angle(a.q_wxyz, b.q_wxyz);
  EXPECT_NEAR(m.rotation_angle_rad(), total_angle, 1e-12);
  const Vec3<double> d = b.p_m - a.p_m;
  double u_prev = -1.0;
  for (double t = 0.0; t <= m.duration_s() + 2 * kT; t += kT) {
    const auto s = m.sample(t);
    // Distance from the straight line through a and b, and position along it.
    const Vec3<double> r = s.p_m - a.p_m;
    const double along = r.dot(d) / d.squaredNorm();
    EXPECT_LT((r - along * d).norm(), 1e-15) << t;
    EXPECT_NEAR(along, s.u, 1e-14);
    EXPECT_GE(s.u, u_prev);
    u_prev = s.u;
    // Orientation: the rotation from the start is u times the whole rotation (slerp).
    EXPECT_NEAR(quat_angle(a.q_wxyz, s.q_wxyz), s.u * total_angle, 1e-9) << t;
    EXPECT_NEAR(quat_angle(s.q_wxyz, b.q_wxyz), (1.0 - s.u) * total_angle, 1e-9) << t;
    EXPECT_NEAR(s.q_wxyz.norm(), 1.0, 1e-14);
  }
  const auto end = m.sample(m.duration_s());
  EXPECT_EQ(end.p_m, b.p_m) << "exactly on the taught point";
  EXPECT_EQ(end.u, 1.0);
  EXPECT_LT(quat_angle(end.q_wxyz, b.q_wxyz), 1e-12);
}

TEST(TrajPath, PureRotationRunsOnTheEquivalentLength) {
  const CartesianPoint<double> a = pose(0.3, 0.0, 0.1, Mat3<double>::Identity());
  const CartesianPoint<double> b = pose(0.3, 0.0, 0.1, axis_angle(Vec3<double>(0, 1, 0), 1.2));
  LinearMove<double> m;
  ASSERT_EQ(LinearMove<double>::plan(a, b, kLim, m), MoveStatus::kOk);
  SCurve<double> ref;
  ASSERT_EQ(SCurve<double>::plan(1.2 * 0.1, kLim.path, ref), ffdrive::traj::SCurveStatus::kOk);
  EXPECT_NEAR(m.duration_s(), ref.duration_s(), 1e-12);
  EXPECT_EQ(LinearMove<double>::plan(a, a, kLim, m), MoveStatus::kDegenerate);
}

TEST(TrajPath, PlanHitsEveryPointOnATickAndStopsThere) {
  const Mat3<double> I = Mat3<double>::Identity();
  const CartesianPoint<double> pts[4] = {
      pose(0.26, 0.29, -0.05, I), pose(0.19, 0.19, 0.26, axis_angle(Vec3<double>(1, 0, 0), 0.4)),
      pose(0.26, -0.09, 0.26, axis_angle(Vec3<double>(0, 1, 0), 0.3)), pose(0.39, -0.05, -0.05, I)};
  PathPlan<double, 4> plan(kT);
  for (int i = 0; i < 3; ++i) {
    ASSERT_EQ(plan.add(pts[i], pts[i + 1], kLim), PathStatus::kOk);
  }
  std::uint32_t expect_ticks = 1;
  for (std::size_t i = 0; i < plan.size(); ++i) {
    const std::uint32_t n = plan.move_ticks(i);
    EXPECT_EQ(n, static_cast<std::uint32_t>(std::ceil(plan.move(i).duration_s() / kT - 1e-12)));
    EXPECT_EQ(plan.move_first_tick(i), expect_ticks);
    expect_ticks += n;
  }
  EXPECT_EQ(plan.total_ticks(), expect_ticks);
  PathCursor<double, 4> c(plan);
  PathSample<double> s{};
  std::uint32_t count = 0, lasts = 0;
  Vec3<double> prev = pts[0].p_m;
  double max_step = 0.0;
  while (c.next(s)) {
    EXPECT_EQ(s.tick, count);
    if (count == 0) {
      EXPECT_EQ(s.p_m, pts[0].p_m);
    }
    for (std::size_t i = 0; i < plan.size(); ++i) {
      if (s.tick == plan.move_first_tick(i) + plan.move_ticks(i) - 1) {
        EXPECT_EQ(s.p_m, pts[i + 1].p_m) << "move " << i << " ends on its point";
        EXPECT_EQ(s.path_speed_m_s, 0.0) << "and stops there";
        EXPECT_EQ(s.move_index, i);
      }
    }
    max_step = std::max(max_step, (s.p_m - prev).norm());
    prev = s.p_m;
    lasts += s.last ? 1u : 0u;
    ++count;
  }
  EXPECT_EQ(count, plan.total_ticks());
  EXPECT_EQ(lasts, 1u);
  EXPECT_TRUE(s.last);
  EXPECT_LE(max_step, 1.5 * kT * (1 + 1e-9)) << "no tick moves faster than v_max";
  EXPECT_FALSE(c.next(s));
  // Fixed capacity: the fifth move is refused, not dropped silently.
  EXPECT_EQ(plan.add(pts[3], pts[0], kLim), PathStatus::kOk);
  EXPECT_EQ(plan.add(pts[0], pts[1], kLim), PathStatus::kFull);
  EXPECT_EQ(plan.size(), 4u);
  EXPECT_EQ(plan.add(pts[0], pts[0], kLim), PathStatus::kFull);
  PathPlan<double, 2> small(kT);
  EXPECT_EQ(small.add(pts[1], pts[1], kLim), PathStatus::kDegenerate);
  EXPECT_EQ(small.add(pts[1], pts[2], MoveLimits<double>{{0.0, 1.0, 1.0}, 0.1}),
            PathStatus::kBadLimits);
}

TEST(TrajPath, FloatPlanAgreesWithDouble) {
  using Mf = Eigen::Matrix3f;
  const Mf R0 = Eigen::AngleAxisf(0.3f, Eigen::Vector3f::UnitZ()).toRotationMatrix();
  const CartesianPoint<float> a{Eigen::Vector3f(0.25f, 0.1f, -0.05f), quat_from_rotation(R0)};
  const CartesianPoint<float> b{Eigen::Vector3f(0.18f, -0.2f, 0.26f),
                                quat_from_rotation(Mf(Mf::Identity()))};
  PathPlan<float, 1> pf(1e-3f);
  ASSERT_EQ(pf.add(a, b, MoveLimits<float>{{1.5f, 50.0f, 2500.0f}, 0.1f}), PathStatus::kOk);
  PathPlan<double, 1> pd(kT);
  ASSERT_EQ(pd.add(CartesianPoint<double>{a.p_m.cast<double>(), a.q_wxyz.cast<double>()},
                   CartesianPoint<double>{b.p_m.cast<double>(), b.q_wxyz.cast<double>()}, kLim),
            PathStatus::kOk);
  ASSERT_EQ(pf.total_ticks(), pd.total_ticks());
  PathCursor<float, 1> cf(pf);
  PathCursor<double, 1> cd(pd);
  PathSample<float> sf{};
  PathSample<double> sd{};
  while (cf.next(sf) && cd.next(sd)) {
    EXPECT_LT((sf.p_m.cast<double>() - sd.p_m).norm(), 2e-6) << sd.tick;
  }
}

}  // namespace
