// The controller's side of docs/reliability.md: watchdog, fault reactions, limits, encoder
// plausibility, torque rate. (The bus side — frames, sequence counters — is tested with the
// CAN codec; fault injection over the plant in tests/sim.)
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/hal/inproc.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/sim/rigid_plant.hpp"

using namespace ffdrive;
using control::Fault;
using control::Method;
using control::Refusal;
using control::State;

namespace {

JointVec<double> pose() {
  JointVec<double> q;
  q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  return q;
}

struct Rig {
  const robot::Description& desc = robot::nominal();
  robot::RneaModel<double> model = robot::make_rnea_model<double>(desc);
  control::ControllerConfig<double> cfg;
  control::Controller<double> ctrl;
  sim::RigidPlant plant{desc, 2};
  hal::InProcessHal hal;
  std::uint32_t tick = 0;
  JointVec<double> last_cmd = JointVec<double>::Zero();
  double max_rate_excess = 0.0;  // > 0: a command stepped more than its rate limit
  bool power_on = false;         // the last tick's TickOutput::power_stage_on

  // zero_j1: the J1 counter value at joint angle 0 (the others read 0 there).
  explicit Rig(Method m = Method::kComplete, std::int64_t zero_j1 = 0)
      : cfg(make_cfg(m, zero_j1)), ctrl(cfg, model) {
    plant.reset(pose());
  }
  static control::ControllerConfig<double> make_cfg(Method m, std::int64_t zero_j1) {
    auto c = control::make_config<double>(
        robot::nominal(), control::place_gains<double>(robot::nominal(), pose()), m);
    c.zero_counts[0] = zero_j1;
    return c;
  }
  std::array<std::uint32_t, kNumJoints> raw() const {
    auto r = plant.encoder_raw();
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      r[j] += static_cast<std::uint32_t>(cfg.zero_counts[j]);
    }
    return r;
  }
  // One tick with the given input; the plant feels the torque only with the power stage on.
  const control::ControllerStatus<double>& step(control::TickInput in, bool advance = true) {
    in.tick = tick++;
    const auto& out = ctrl.tick(in, hal);
    JointVec<double> tau = JointVec<double>::Zero();
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const auto i = static_cast<Eigen::Index>(j);
      const double t = out.motor_torque_Nm[j] * desc.drives[j].gear_ratio;
      EXPECT_TRUE(std::isfinite(t));
      EXPECT_LE(std::abs(t), cfg.torque_limit_Nm(i) * (1 + 1e-12));
      max_rate_excess =
          std::max(max_rate_excess, std::abs(ctrl.status().torque.command(i) - last_cmd(i)) -
                                        cfg.torque_rate_limit_Nm_per_tick(i));
      if (out.power_stage_on)
        tau(i) = t;
    }
    last_cmd = ctrl.status().torque.command;
    power_on = out.power_stage_on;
    if (advance)
      plant.advance(tau);
    return ctrl.status();
  }
  const control::ControllerStatus<double>& step() {
    control::TickInput in;
    in.encoder_raw = raw();
    return step(in);
  }
  void enable_and_settle(int ticks = 300) {
    step();
    ASSERT_EQ(ctrl.enable(), Refusal::kNone);
    for (int i = 0; i < ticks; ++i)
      step();
  }
  bool has(Fault f) const { return (ctrl.status().faults & control::bits(f)) != 0u; }
};

}  // namespace

// docs/reliability.md: feed at 0.7·T_wd for 10⁶ ticks: zero trips; stop feeding: fault by T_wd + 1.
TEST(Safety, WatchdogNeverTripsAtSevenTenthsOfItsTimeout) {
  Rig r(Method::kGravity);
  r.enable_and_settle(50);
  ASSERT_EQ(r.ctrl.state(), State::kHolding) << "faults " << r.ctrl.status().faults;
  const std::uint32_t twd = r.cfg.watchdog_ticks;
  const auto period = static_cast<std::uint32_t>(0.7 * twd);  // a frame every 14 ticks
  control::TickInput in;
  in.encoder_raw = r.raw();
  // The arm holds still: the plant is not stepped, so a million ticks stay cheap.
  for (std::uint32_t k = 0; k < 1'000'000; ++k) {
    in.feedback_fresh = (k % period) == 0;
    in.tick = r.tick++;
    r.ctrl.tick(in, r.hal);
    if (r.ctrl.state() != State::kHolding) {
      ADD_FAILURE() << "tick " << k << ": faults " << r.ctrl.status().faults;
      break;
    }
  }
  EXPECT_EQ(r.ctrl.state(), State::kHolding);
  EXPECT_EQ(r.ctrl.status().fault_history & control::bits(Fault::kWatchdog), 0u);
  EXPECT_EQ(r.ctrl.status().max_stale_ticks, period - 1);
  // One last frame, then stop feeding.
  in.feedback_fresh = true;
  in.tick = r.tick++;
  r.ctrl.tick(in, r.hal);
  in.feedback_fresh = false;
  std::uint32_t ticks = 0;
  while (r.ctrl.state() == State::kHolding && ticks < 10 * twd) {
    in.tick = r.tick++;
    r.ctrl.tick(in, r.hal);
    ++ticks;
  }
  EXPECT_TRUE(r.has(Fault::kWatchdog));
  EXPECT_EQ(ticks, twd + 1) << "latched at T_wd + 1 ticks after the last frame";
}

// Category 1: the arm is held with G(q) + PD; drift stays under 0.01 rad until torque off.
TEST(Safety, WatchdogHoldsTheArmThenRemovesTorqueIfTheCausePersists) {
  Rig r(Method::kComplete);
  r.enable_and_settle();
  const JointVec<double> q_before = r.plant.q();
  control::TickInput stale;
  stale.feedback_fresh = false;
  stale.encoder_raw = r.raw();
  double drift = 0.0;
  int ticks = 0;
  while (!r.ctrl.status().fault_torque_off && ticks < 5000) {
    r.step(stale);
    drift = std::max(drift, (r.plant.q() - q_before).cwiseAbs().maxCoeff());
    ++ticks;
  }
  EXPECT_TRUE(r.has(Fault::kWatchdog));
  EXPECT_EQ(r.ctrl.state(), State::kFault);
  EXPECT_LE(drift, 0.01);
  EXPECT_EQ(ticks, static_cast<int>(r.cfg.watchdog_ticks + 1 + r.cfg.fault_hold_ticks));
  EXPECT_EQ(r.ctrl.clear_fault(), Refusal::kCauseActive) << "feedback still missing";
  for (int i = 0; i < 10; ++i)
    r.step(stale);
  EXPECT_FALSE(r.power_on);
  r.plant.reset(q_before);
  r.step();  // feedback is back
  EXPECT_EQ(r.ctrl.state(), State::kFault) << "latched until an explicit clear";
  EXPECT_EQ(r.ctrl.clear_fault(), Refusal::kNone);
  EXPECT_EQ(r.ctrl.state(), State::kDisabled);
  EXPECT_LE(r.max_rate_excess, 1e-9);
}

// The hold ends in torque off only if the cause persists: for the watchdog, feedback missing
// for longer than its tolerance again — not a single late frame when the hold runs out (the
// hil real-time run once dropped the arm that way). Holding goes on, checked every tick.
TEST(Safety, HoldEndsInTorqueOffOnlyWhileFeedbackIsMissingBeyondItsTolerance) {
  Rig r(Method::kComplete);
  r.enable_and_settle();
  control::TickInput stale;
  stale.feedback_fresh = false;
  for (std::uint32_t i = 0; i <= r.cfg.watchdog_ticks; ++i)
    r.step(stale);
  ASSERT_TRUE(r.has(Fault::kWatchdog));
  const JointVec<double> q_latch = r.plant.q();
  // Feedback back but lossy: every 4th frame late, through and well past the hold's end.
  double drift = 0.0;
  for (std::uint32_t k = 0; k < r.cfg.fault_hold_ticks + 300; ++k) {
    if (k % 4 == 3)
      r.step(stale);
    else
      r.step();
    ASSERT_FALSE(r.ctrl.status().fault_torque_off) << "tick " << k;
    drift = std::max(drift, (r.plant.q() - q_latch).cwiseAbs().maxCoeff());
  }
  EXPECT_EQ(r.ctrl.state(), State::kFault) << "latched until an explicit clear";
  EXPECT_TRUE(r.power_on);
  EXPECT_LE(drift, 0.01);
  // Feedback gone again for good (the loop's last tick was already a late one): torque off once
  // it is missing beyond the tolerance.
  std::uint32_t ticks = 1;
  while (!r.ctrl.status().fault_torque_off && ticks < 1000) {
    r.step(stale);
    ++ticks;
  }
  EXPECT_EQ(ticks, r.cfg.watchdog_ticks + 1);
  EXPECT_LE(r.max_rate_excess, 1e-9);
}

TEST(Safety, ShortFeedbackGapsAreCoastedWithoutAFault) {
  Rig r(Method::kComplete);
  r.enable_and_settle();
  for (int burst = 1; burst <= static_cast<int>(r.cfg.watchdog_ticks); ++burst) {
    control::TickInput stale;
    stale.feedback_fresh = false;
    for (int i = 0; i < burst; ++i)
      r.step(stale);
    for (int i = 0; i < 30; ++i)
      r.step();
  }
  EXPECT_EQ(r.ctrl.state(), State::kHolding);
  EXPECT_EQ(r.ctrl.status().max_stale_ticks, r.cfg.watchdog_ticks);
}

TEST(Safety, EncoderSpikeIsRejectedWithoutADerivativeSpike) {
  Rig r(Method::kComplete);
  r.enable_and_settle();
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    control::TickInput in;
    in.encoder_raw = r.raw();
    in.encoder_raw[j] += 50'000u;  // one bad reading
    const std::uint32_t before = r.ctrl.status().encoder_glitches;
    const auto& st = r.step(in);
    EXPECT_EQ(st.encoder_glitches, before + 1) << "flagged at once, joint " << j + 1;
    EXPECT_LT(st.qd_rad_s.cwiseAbs().maxCoeff(), 1e-3) << "no derivative spike";
    for (int i = 0; i < 20; ++i)
      r.step();
    EXPECT_EQ(r.ctrl.state(), State::kHolding) << "a single glitch is not a fault";
  }
}

TEST(Safety, PersistentEncoderJumpLatchesWithinTwoTicks) {
  Rig r(Method::kGravity);
  r.enable_and_settle();
  int ticks = 0;
  while (r.ctrl.state() == State::kHolding && ticks < 10) {
    control::TickInput in;
    in.encoder_raw = r.raw();
    in.encoder_raw[2] += 200'000u;  // the counter jumped and stays off
    r.step(in);
    ++ticks;
  }
  EXPECT_EQ(ticks, 2);
  EXPECT_TRUE(r.has(Fault::kEncoderInvalid));
  EXPECT_FALSE(r.hal.power_stage_on) << "category 0: torque off at once";
}

TEST(Safety, StuckEncoderOnAMovingJointLatchesWithinTwoTicks) {
  Rig r(Method::kComplete);
  r.enable_and_settle();
  // Move joint 1 at constant speed (a ramp of points).
  JointVec<double> q = pose();
  auto push_ramp = [&](int n) {
    for (int k = 0; k < n; ++k) {
      traj::QueuedPoint p;
      q(0) += 0.5 * kTick_s;  // 0.5 rad/s
      ASSERT_EQ(traj::rad_to_q28(q, p.q_q28), traj::AngleStatus::kOk);
      ASSERT_EQ(r.ctrl.queue().push(p), traj::RingStatus::kOk);
    }
  };
  push_ramp(1);
  JointVec<double> first = pose();
  first(0) = q(0);
  // Start from the held point: the first point is one small step away.
  ASSERT_EQ(r.ctrl.start(), Refusal::kNone);
  push_ramp(200);
  for (int i = 0; i < 150; ++i)
    r.step();
  ASSERT_EQ(r.ctrl.state(), State::kTracking);
  const auto frozen = r.raw();
  int ticks = 0;
  while (r.ctrl.state() == State::kTracking && ticks < 10) {
    control::TickInput in;
    in.encoder_raw = r.raw();
    in.encoder_raw[0] = frozen[0];
    r.step(in);
    ++ticks;
  }
  EXPECT_LE(ticks, 3);  // the first frozen reading is still a plausible step
  EXPECT_TRUE(r.has(Fault::kEncoderInvalid));
}

// A gap beyond the watchdog while J1 moves, during which the joint stops (the drive's quick
// stop holds it): the true readings after the gap must not be taken for glitches — no
// kEncoderInvalid (category 0 would drop the arm), the watchdog alone, latched at T_wd + 1.
// Seen over vcan: the reading after the re-reference was judged against the gap's mean speed.
TEST(Safety, TrueReadingsAfterAGapBeyondTheWatchdogAreNotAnEncoderFault) {
  Rig r(Method::kComplete);
  r.enable_and_settle();
  JointVec<double> q = pose();
  double v_rad_s = 0.0;
  auto push_ramp = [&](int n) {  // J1 speeds up at 5 rad/s² to 1.5 rad/s, then keeps it
    for (int k = 0; k < n; ++k) {
      traj::QueuedPoint p;
      v_rad_s = std::min(1.5, v_rad_s + 5.0 * kTick_s);
      q(0) += v_rad_s * kTick_s;
      ASSERT_EQ(traj::rad_to_q28(q, p.q_q28), traj::AngleStatus::kOk);
      ASSERT_EQ(r.ctrl.queue().push(p), traj::RingStatus::kOk);
    }
  };
  push_ramp(1);
  ASSERT_EQ(r.ctrl.start(), Refusal::kNone);
  push_ramp(100);  // 100 ticks ahead, also through the gap
  for (int i = 0; i < 400; ++i) {
    push_ramp(1);
    r.step();
  }
  ASSERT_EQ(r.ctrl.state(), State::kTracking);
  const auto before = r.raw();
  r.step();
  const auto at_gap = r.raw();
  const std::int32_t step = static_cast<std::int32_t>(at_gap[0] - before[0]);
  ASSERT_GT(std::abs(step), 10);  // J1 really moves
  const std::uint32_t wd = r.cfg.watchdog_ticks;
  control::TickInput stale;
  stale.feedback_fresh = false;
  stale.encoder_raw = at_gap;
  const std::uint32_t gap = wd + 15;
  for (std::uint32_t k = 1; k <= gap; ++k) {
    r.step(stale, false);
    EXPECT_EQ(r.has(Fault::kWatchdog), k > wd) << "gap tick " << k;
  }
  // Meanwhile J1 went on for 15 ticks at its speed and stopped there.
  auto stopped = at_gap;
  stopped[0] += static_cast<std::uint32_t>(15 * step);
  for (int k = 0; k < 100; ++k) {
    control::TickInput in;
    in.encoder_raw = stopped;
    r.step(in, false);
    ASSERT_EQ(r.ctrl.status().faults, control::bits(Fault::kWatchdog)) << "tick " << k;
  }
  EXPECT_EQ(r.ctrl.state(), State::kFault);
  EXPECT_TRUE(r.power_on);  // the category-1 hold goes on, torque on, feedback back
}

// A gap shorter than the watchdog, coasted through at the last speed, while the joint really
// slowed down (a drive's quick stop, a collision): the first reading after it corrects the
// estimate by many ticks' worth of motion at once. That correction is not motion: the speed is
// the mean over the gap, so it trips no velocity limit and kicks no D term.
TEST(Safety, ACorrectionAfterACoastedGapIsNotSpeed) {
  Rig r(Method::kComplete);
  r.enable_and_settle();
  JointVec<double> q = pose();
  double v_rad_s = 0.0;
  auto push_ramp = [&](int n) {  // J1 speeds up at 5 rad/s² to 1.5 rad/s, then keeps it
    for (int k = 0; k < n; ++k) {
      traj::QueuedPoint p;
      v_rad_s = std::min(1.5, v_rad_s + 5.0 * kTick_s);
      q(0) += v_rad_s * kTick_s;
      ASSERT_EQ(traj::rad_to_q28(q, p.q_q28), traj::AngleStatus::kOk);
      ASSERT_EQ(r.ctrl.queue().push(p), traj::RingStatus::kOk);
    }
  };
  push_ramp(1);
  ASSERT_EQ(r.ctrl.start(), Refusal::kNone);
  push_ramp(100);
  for (int i = 0; i < 400; ++i) {
    push_ramp(1);
    r.step();
  }
  ASSERT_EQ(r.ctrl.state(), State::kTracking);
  const auto before = r.raw();
  r.step();
  const auto at_gap = r.raw();  // the last reading before the gap
  const std::int32_t step = static_cast<std::int32_t>(at_gap[0] - before[0]);
  ASSERT_GT(std::abs(step), 10);
  const double q_at_gap = r.ctrl.status().q_rad(0);
  const std::uint32_t gap = 13;
  ASSERT_LT(gap, r.cfg.watchdog_ticks);
  control::TickInput stale;
  stale.feedback_fresh = false;
  stale.encoder_raw = at_gap;
  for (std::uint32_t k = 0; k < gap; ++k) {
    push_ramp(1);
    r.step(stale, false);
  }
  // The joint moved on for 3 ticks and stopped; the estimate coasted 13 ticks at the old speed.
  auto back = at_gap;
  back[0] += static_cast<std::uint32_t>(3 * step);
  control::TickInput in;
  in.encoder_raw = back;
  push_ramp(1);
  const auto& st = r.step(in, false);
  EXPECT_EQ(st.faults, 0u) << "no velocity limit (0x40) from the correction";
  const double mean_rad_s = (st.q_rad(0) - q_at_gap) / ((gap + 1) * kTick_s);
  // To the integer mean's rounding: one Q3.28 step per tick, 2^-28 rad / 1 ms = 3.7e-6 rad/s.
  EXPECT_NEAR(st.qd_rad_s(0), mean_rad_s, std::ldexp(1.0, -28) / kTick_s)
      << "the speed is the mean over the gap";
  // The D term sees the reference's motion minus the joint's mean speed, not the correction.
  const double d_part = st.torque.pd(0) - r.cfg.gains.kp_Nm_per_rad(0) * st.error_rad(0);
  EXPECT_LE(std::abs(d_part), r.cfg.gains.kd_Nms_per_rad(0) * (1.5 - mean_rad_s + 0.05));
  EXPECT_EQ(r.ctrl.state(), State::kTracking);
}

TEST(Safety, PositionIsContinuousThroughACounterWrap) {
  // J1's counter reads 2^32 − 2000 at the start pose, so it wraps to 0 as the joint moves on.
  const robot::Drive& d1 = robot::nominal().drives[0];
  const auto start_counts = static_cast<std::int64_t>(
      std::llround(pose()(0) * d1.gear_ratio * d1.encoder_counts_per_rev / (2.0 * M_PI)));
  Rig r(Method::kComplete, -start_counts - 2000);
  ASSERT_EQ(r.raw()[0], 0xFFFFFFFFu - 1999u);
  r.enable_and_settle(10);
  ASSERT_EQ(r.ctrl.state(), State::kHolding);
  JointVec<double> q = pose();
  std::vector<traj::QueuedPoint> pts;
  for (int k = 0; k < 3000; ++k) {
    const double s = k / 2999.0;
    JointVec<double> qk = q;
    qk(0) += 0.6 * (s * s * (3 - 2 * s));
    traj::QueuedPoint p;
    ASSERT_EQ(traj::rad_to_q28(qk, p.q_q28), traj::AngleStatus::kOk);
    p.last = k == 2999;
    pts.push_back(p);
  }
  std::size_t next = 0;
  auto feed = [&] {
    while (next < pts.size() && r.ctrl.queue().push(pts[next]) == traj::RingStatus::kOk)
      ++next;
  };
  feed();
  ASSERT_EQ(r.ctrl.start(), Refusal::kNone);
  double max_jump = 0.0;
  double prev = r.ctrl.status().q_rad(0);
  bool wrapped = false;
  std::uint32_t prev_raw = r.raw()[0];
  while (r.ctrl.state() == State::kTracking) {
    feed();
    const auto& st = r.step();
    max_jump = std::max(max_jump, std::abs(st.q_rad(0) - prev));
    prev = st.q_rad(0);
    const std::uint32_t raw = r.raw()[0];
    wrapped = wrapped || (raw < prev_raw && prev_raw - raw > 0x80000000u) ||
              (raw > prev_raw && raw - prev_raw > 0x80000000u);
    prev_raw = raw;
  }
  EXPECT_EQ(r.ctrl.state(), State::kHolding);
  EXPECT_TRUE(wrapped) << "the counter went through 2^32";
  EXPECT_EQ(r.ctrl.status().encoder_glitches, 0u);
  EXPECT_LT(max_jump, 0.002);
  EXPECT_NEAR(r.plant.q()(0), q(0) + 0.6, 1e-4);
}

// docs/reliability.md: setpoint outside Table 1 or a jump larger than v_max·T: rejected before
// motion, on every joint and limit.
TEST(Safety, QueuedPointsBreakingAnyLimitAreRefusedOnEveryJoint) {
  const robot::Description& d = robot::nominal();
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    for (int kind = 0; kind < 3; ++kind) {  // below min, above max, jump
      Rig r(Method::kComplete);
      r.enable_and_settle(20);
      const auto i = static_cast<Eigen::Index>(j);
      JointVec<double> q = r.ctrl.status().q_rad;
      std::vector<traj::QueuedPoint> pts;
      for (int k = 0; k < 40; ++k) {
        JointVec<double> qk = q;
        if (k == 20) {
          qk(i) = kind == 0   ? d.q_min_rad(i) - 0.01
                  : kind == 1 ? d.q_max_rad(i) + 0.01
                              : q(i) + 1.5 * d.qd_max_rad_s(i) * kTick_s;
        }
        traj::QueuedPoint p;
        ASSERT_EQ(traj::rad_to_q28(qk, p.q_q28), traj::AngleStatus::kOk);
        p.last = k == 39;
        pts.push_back(p);
      }
      for (const auto& p : pts)
        ASSERT_EQ(r.ctrl.queue().push(p), traj::RingStatus::kOk);
      ASSERT_EQ(r.ctrl.start(), Refusal::kNone);
      double max_ref_dev = 0.0;
      for (int k = 0; k < 40; ++k) {
        const auto& st = r.step();
        max_ref_dev = std::max(max_ref_dev, std::abs(st.q_ref_rad(i) - q(i)));
      }
      EXPECT_TRUE(r.has(Fault::kReferenceInvalid)) << "joint " << j + 1 << " kind " << kind;
      EXPECT_LT(max_ref_dev, 1e-4) << "the bad point never became a setpoint";
    }
  }
}

TEST(Safety, MeasuredPositionBeyondTable1Latches) {
  Rig r(Method::kGravity);
  r.enable_and_settle(10);
  // Drag joint 5 out of its range (as a collision or a slipping gear would).
  JointVec<double> q = r.plant.q();
  q(4) = robot::nominal().q_min_rad(4) - 0.05;
  r.plant.reset(q);
  control::TickInput in;
  in.encoder_raw = r.raw();
  r.ctrl.clear_fault();
  for (int i = 0; i < 3 && r.ctrl.state() != State::kFault; ++i)
    r.step(in, false);
  EXPECT_TRUE(r.has(Fault::kPositionLimit) || r.has(Fault::kEncoderInvalid));
}

TEST(Safety, TorqueCommandsNeverStepMoreThanTheRateLimit) {
  Rig r(Method::kComplete);
  r.enable_and_settle(100);
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> coin(0, 9);
  for (int k = 0; k < 5000; ++k) {
    control::TickInput in;
    in.encoder_raw = r.raw();
    in.feedback_fresh = coin(rng) != 0;
    if (coin(rng) == 0)
      in.encoder_raw[static_cast<std::size_t>(k % 6)] ^= 0x00400000u;
    r.step(in);
    if (r.ctrl.state() == State::kFault && r.ctrl.clear_fault() == Refusal::kNone) {
      r.ctrl.enable();
    }
    if (r.ctrl.state() == State::kDisabled)
      r.ctrl.enable();
  }
  EXPECT_LE(r.max_rate_excess, 1e-9);
}
