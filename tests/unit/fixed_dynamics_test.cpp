// The same RNEA and controller templates in fixed point and float, cross-checked against the
// double reference. The RNEA tests run Q31.32 (the former M3 scalar, kept as the exact 64-bit
// reference arithmetic): inside the operating envelope its complete feedforward stays within
// 0.2 % of each joint's rated torque with zero saturation events; beyond the envelope it
// saturates, counts, and stays bounded. The controller tests run the M3 variant's scalar
// (Q15.16, whose RNEA is tested in q16_test.cpp): the tick against double on the same inputs.

// 10^5 states through three RNEA instantiations is compute-bound Eigen code: keep it optimised
// in the Debug+ASan tree too (the sanitizers still instrument every operation), so the test
// stays well under a minute there.
#if defined(__GNUC__) && !defined(__clang__) && !defined(__OPTIMIZE__)
#pragma GCC optimize("O2")
#endif

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/fixed/fixed.hpp"
#include "ffdrive/hal/inproc.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "ffdrive/variant.hpp"
#include "unit/envelope.hpp"

using namespace ffdrive;
using fixed::Fixed;
using M3Fixed = M3Scalar;  // the controller tests: the M3 variant's scalar (Q15.16)

namespace {

using test::Envelope;
using test::rated_Nm;

}  // namespace

TEST(FixedDynamics, CompleteFeedforwardWithinRatedTolerance100kStates) {
  Envelope env;
  const auto m_ref = robot::make_rnea_model<double>(env.d);
  const auto m_fix = robot::make_rnea_model<Fixed>(env.d);
  const auto m_flt = robot::make_rnea_model<float>(env.d);
  robot::RneaData<double> d_ref;
  robot::RneaData<Fixed> d_fix;
  robot::RneaData<float> d_flt;
  const JointVec<double> rated = rated_Nm();
  JointVec<double> worst_fix = JointVec<double>::Zero(), worst_flt = JointVec<double>::Zero();
  double peak_torque = 0.0;
  fixed::reset_saturation_counters();
  JointVec<double> q, qd, qdd;
  constexpr int kStates = 100'000;
  for (int k = 0; k < kStates; ++k) {
    env.draw(q, qd, qdd);
    const auto& ref = robot::inverse_dynamics_terms(m_ref, d_ref, q, qd, qdd);
    const auto& fx = robot::inverse_dynamics_terms(m_fix, d_fix, JointVec<Fixed>(q.cast<Fixed>()),
                                                   JointVec<Fixed>(qd.cast<Fixed>()),
                                                   JointVec<Fixed>(qdd.cast<Fixed>()));
    const auto& fl = robot::inverse_dynamics_terms(m_flt, d_flt, JointVec<float>(q.cast<float>()),
                                                   JointVec<float>(qd.cast<float>()),
                                                   JointVec<float>(qdd.cast<float>()));
    for (Eigen::Index j = 0; j < 6; ++j) {
      const double e_fix = std::abs(static_cast<double>(fx.total(j)) - ref.total(j)) / rated(j);
      const double e_flt = std::abs(static_cast<double>(fl.total(j)) - ref.total(j)) / rated(j);
      worst_fix(j) = std::max(worst_fix(j), e_fix);
      worst_flt(j) = std::max(worst_flt(j), e_flt);
      peak_torque = std::max(peak_torque, std::abs(ref.total(j)));
    }
  }
  std::printf("worst |fixed - double| / rated per joint [%%]: ");
  for (Eigen::Index j = 0; j < 6; ++j)
    std::printf("%.2e ", 100.0 * worst_fix(j));
  std::printf("\nworst |float - double| / rated per joint [%%]: ");
  for (Eigen::Index j = 0; j < 6; ++j)
    std::printf("%.2e ", 100.0 * worst_flt(j));
  std::printf("\npeak |tau| over the states %.1f N m; saturation events %u\n", peak_torque,
              fixed::saturation_counters().total());
  EXPECT_EQ(fixed::saturation_counters().total(), 0u);
  for (Eigen::Index j = 0; j < 6; ++j) {
    EXPECT_LE(worst_fix(j), 0.002) << "joint " << j;
  }
}

// The envelope's corners (every joint at a limit of q, qd and qdd at once): still accurate, no
// saturation. The format's headroom starts far beyond them.
TEST(FixedDynamics, EnvelopeCornersAccurateNoSaturation) {
  const auto& d = robot::nominal();
  const auto m_ref = robot::make_rnea_model<double>(d);
  const auto m_fix = robot::make_rnea_model<Fixed>(d);
  robot::RneaData<double> d_ref;
  robot::RneaData<Fixed> d_fix;
  const JointVec<double> rated = rated_Nm();
  fixed::reset_saturation_counters();
  for (int corner = 0; corner < 64; ++corner) {
    JointVec<double> q, qd, qdd;
    for (Eigen::Index j = 0; j < 6; ++j) {
      const bool hi = ((corner >> j) & 1) != 0;
      q(j) = hi ? d.q_max_rad(j) : d.q_min_rad(j);
      qd(j) = hi ? d.qd_max_rad_s(j) : -d.qd_max_rad_s(j);
      qdd(j) = ((corner >> ((j + 3) % 6)) & 1) != 0 ? d.qdd_max_rad_s2(j) : -d.qdd_max_rad_s2(j);
    }
    const auto& ref = robot::inverse_dynamics_terms(m_ref, d_ref, q, qd, qdd);
    const auto& fx = robot::inverse_dynamics_terms(m_fix, d_fix, JointVec<Fixed>(q.cast<Fixed>()),
                                                   JointVec<Fixed>(qd.cast<Fixed>()),
                                                   JointVec<Fixed>(qdd.cast<Fixed>()));
    for (Eigen::Index j = 0; j < 6; ++j)
      EXPECT_LE(std::abs(static_cast<double>(fx.total(j)) - ref.total(j)), 0.002 * rated(j));
  }
  EXPECT_EQ(fixed::saturation_counters().total(), 0u);
}

// Beyond the envelope: velocities of 10^5·qd_max make the centripetal products leave ±2^31;
// accelerations of 10^10 rad/s² leave the range at conversion. Every such event is counted, the
// terms stay finite (a fixed-point value always is) and bounded by the format.
TEST(FixedDynamics, BeyondEnvelopeSaturatesCountsStaysBounded) {
  const auto& d = robot::nominal();
  const auto m_fix = robot::make_rnea_model<Fixed>(d);
  robot::RneaData<Fixed> d_fix;
  // Headroom: 1000× the envelope's velocities and 10^5× its accelerations still fit.
  const double scales[] = {1e3, 1e5, 1e6, 1e8};
  for (const double s : scales) {
    fixed::reset_saturation_counters();
    JointVec<double> q, qd, qdd;
    q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
    qd = d.qd_max_rad_s * s;
    qdd = d.qdd_max_rad_s2 * s * 100.0;
    const auto& fx = robot::inverse_dynamics_terms(m_fix, d_fix, JointVec<Fixed>(q.cast<Fixed>()),
                                                   JointVec<Fixed>(qd.cast<Fixed>()),
                                                   JointVec<Fixed>(qdd.cast<Fixed>()));
    if (s < 1e4)
      EXPECT_EQ(fixed::saturation_counters().total(), 0u) << "scale " << s;
    else
      EXPECT_GT(fixed::saturation_counters().total(), 0u) << "scale " << s;
    for (Eigen::Index j = 0; j < 6; ++j) {
      EXPECT_LE(fixed::abs(fx.total(j)).raw(), Fixed::kMaxRaw);
      EXPECT_GE(fx.total(j).raw(), -Fixed::kMaxRaw);
    }
  }
}

// The whole tick in the M3's fixed point against double, on the same encoder inputs: a hold
// against gravity then a fast joint move with the complete method. Same template; torque
// commands agree within 0.2 % of rated torque, states agree tick by tick, no saturation.
TEST(FixedController, TickMatchesDoubleOnSameInputs) {
  const auto& desc = robot::nominal();
  JointVec<double> pose;
  pose << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  const auto gains = control::place_gains<double>(desc, pose);
  control::Gains<M3Fixed> gains_fix;
  gains_fix.kp_Nm_per_rad = gains.kp_Nm_per_rad.cast<M3Fixed>();
  gains_fix.kd_Nms_per_rad = gains.kd_Nms_per_rad.cast<M3Fixed>();
  const auto m_ref = robot::make_rnea_model<double>(desc);
  const auto m_fix = robot::make_rnea_model<M3Fixed>(desc);
  control::Controller<double> c_ref(
      control::make_config<double>(desc, gains, control::Method::kComplete), m_ref);
  control::Controller<M3Fixed> c_fix(
      control::make_config<M3Fixed>(desc, gains_fix, control::Method::kComplete), m_fix);
  hal::InProcessHal hal;
  const JointVec<double> rated = rated_Nm();

  // Encoder counts of a pose: q·N·counts/2π.
  auto counts = [&](const JointVec<double>& q) {
    std::array<std::uint32_t, kNumJoints> raw{};
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const auto& dr = desc.drives[j];
      raw[j] = static_cast<std::uint32_t>(static_cast<std::int64_t>(
          std::llround(q(static_cast<Eigen::Index>(j)) * dr.gear_ratio * dr.encoder_counts_per_rev /
                       (2.0 * 3.14159265358979323846))));
    }
    return raw;
  };
  fixed::reset_saturation_counters();
  // A quintic joint move of 400 ms queued after enable.
  JointVec<double> delta;
  delta << 0.6, -0.4, 0.5, 0.8, 0.6, -0.9;
  constexpr int kMove = 400;
  int next_point = 0;
  double worst = 0.0;
  for (std::uint32_t t = 0; t < 900; ++t) {
    if (t == 1) {
      ASSERT_EQ(c_ref.enable(), control::Refusal::kNone);
      ASSERT_EQ(c_fix.enable(), control::Refusal::kNone);
    }
    auto point = [&](int k) {
      const double s = static_cast<double>(k) / (kMove - 1);
      const double b = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
      traj::QueuedPoint p;
      EXPECT_EQ(traj::rad_to_q28(JointVec<double>(pose + b * delta), p.q_q28),
                traj::AngleStatus::kOk);
      p.last = k == kMove - 1;
      return p;
    };
    while (t >= 10 && next_point < kMove && c_ref.queue().size() < 200) {
      const auto p = point(next_point++);
      ASSERT_EQ(c_ref.queue().push(p), traj::RingStatus::kOk);
      ASSERT_EQ(c_fix.queue().push(p), traj::RingStatus::kOk);
    }
    if (t == 20) {
      ASSERT_EQ(c_ref.start(), control::Refusal::kNone);
      ASSERT_EQ(c_fix.start(), control::Refusal::kNone);
    }
    // The arm lags the reference by a little: encoder pose from the reference 3 ticks back.
    const double s = std::clamp((static_cast<double>(t) - 23.0) / (kMove - 1), 0.0, 1.0);
    const double b = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
    control::TickInput in;
    in.tick = t;
    in.encoder_raw = counts(JointVec<double>(pose + b * delta));
    const auto& o_ref = c_ref.tick(in, hal);
    const auto& o_fix = c_fix.tick(in, hal);
    ASSERT_EQ(c_ref.state(), c_fix.state()) << "tick " << t;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const double n = desc.drives[j].gear_ratio;
      const double e = std::abs(static_cast<double>(o_fix.motor_torque_Nm[j]) * n -
                                o_ref.motor_torque_Nm[j] * n) /
                       rated(static_cast<Eigen::Index>(j));
      worst = std::max(worst, e);
    }
  }
  std::printf("controller tick: worst |fixed - double| joint torque / rated %.2e %%\n",
              100.0 * worst);
  EXPECT_EQ(c_fix.state(), control::State::kHolding);
  EXPECT_LE(worst, 0.002);
  EXPECT_EQ(fixed::saturation_counters().total(), 0u);
}

// At the envelope's edge through the real entry point: a reference that zig-zags by 0.99 of
// the largest step the queue accepts (qd_max·T) demands q̈* ≈ 2·qd_max/T, far above qdd_max.
// The fixed-point tick clamps every joint to its torque limit, counts the saturated ticks like
// the double tick does and never exceeds the limit; the only range events are the feedforward
// stage's input limits, counted.
TEST(FixedController, EnvelopeEdgeReferenceSaturatesTorqueCounted) {
  const auto& desc = robot::nominal();
  JointVec<double> pose;
  pose << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  const auto gains = control::place_gains<double>(desc, pose);
  control::Gains<M3Fixed> gains_fix;
  gains_fix.kp_Nm_per_rad = gains.kp_Nm_per_rad.cast<M3Fixed>();
  gains_fix.kd_Nms_per_rad = gains.kd_Nms_per_rad.cast<M3Fixed>();
  const auto m_ref = robot::make_rnea_model<double>(desc);
  const auto m_fix = robot::make_rnea_model<M3Fixed>(desc);
  control::Controller<double> c_ref(
      control::make_config<double>(desc, gains, control::Method::kComplete), m_ref);
  control::Controller<M3Fixed> c_fix(
      control::make_config<M3Fixed>(desc, gains_fix, control::Method::kComplete), m_fix);
  hal::InProcessHal hal;
  std::array<std::uint32_t, kNumJoints> raw{};
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto& dr = desc.drives[j];
    raw[j] = static_cast<std::uint32_t>(static_cast<std::int64_t>(
        std::llround(pose(static_cast<Eigen::Index>(j)) * dr.gear_ratio *
                     dr.encoder_counts_per_rev / (2.0 * 3.14159265358979323846))));
  }
  fixed::reset_saturation_counters();
  constexpr int kPoints = 60;
  bool started = false;
  std::uint32_t ticks_at_limit = 0;
  for (std::uint32_t t = 0; t < 200; ++t) {
    if (t == 1) {
      ASSERT_EQ(c_ref.enable(), control::Refusal::kNone);
      ASSERT_EQ(c_fix.enable(), control::Refusal::kNone);
      for (int k = 0; k < kPoints; ++k) {
        const JointVec<double> q = pose + ((k % 2) == 1 ? 0.99 : 0.0) * desc.qd_max_rad_s * kTick_s;
        traj::QueuedPoint p;
        ASSERT_EQ(traj::rad_to_q28(q, p.q_q28), traj::AngleStatus::kOk);
        p.last = k == kPoints - 1;
        ASSERT_EQ(c_ref.queue().push(p), traj::RingStatus::kOk);
        ASSERT_EQ(c_fix.queue().push(p), traj::RingStatus::kOk);
      }
    }
    if (t == 3) {
      ASSERT_EQ(c_ref.start(), control::Refusal::kNone);
      ASSERT_EQ(c_fix.start(), control::Refusal::kNone);
      started = true;
    }
    control::TickInput in;
    in.tick = t;
    in.encoder_raw = raw;
    c_ref.tick(in, hal);
    const auto& o_fix = c_fix.tick(in, hal);
    ASSERT_EQ(c_ref.state(), c_fix.state()) << "tick " << t;
    ASSERT_EQ(c_ref.status().saturated_mask, c_fix.status().saturated_mask) << "tick " << t;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const double joint_Nm =
          static_cast<double>(o_fix.motor_torque_Nm[j]) * desc.drives[j].gear_ratio;
      EXPECT_LE(std::abs(joint_Nm), desc.drives[j].peak_joint_torque_Nm() * (1.0 + 1e-9));
    }
    if (c_fix.status().saturated_mask == 0x3Fu)
      ++ticks_at_limit;
  }
  EXPECT_TRUE(started);
  std::printf(
      "edge reference: %u saturated ticks (double %u), %u with all six joints at the "
      "limit; fixed-point range events %u\n",
      c_fix.status().saturated_ticks, c_ref.status().saturated_ticks, ticks_at_limit,
      fixed::saturation_counters().total());
  EXPECT_GT(c_fix.status().saturated_ticks, 20u);
  EXPECT_EQ(c_fix.status().saturated_ticks, c_ref.status().saturated_ticks);
  // q̈* of this reference is beyond what the feedforward stage takes (24 qdd_max, docs/
  // fixed-point.md): limited there and counted, and nowhere else.
  const auto& sat = fixed::saturation_counters();
  EXPECT_GT(sat.bound, 0u);
  EXPECT_EQ(sat.total(), sat.bound);
  EXPECT_EQ(c_fix.state(), control::State::kHolding);
}
