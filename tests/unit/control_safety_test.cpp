// The controller's side of docs/reliability.md: watchdog, fault reactions, limits, encoder
// plausibility, torque rate. (The bus side — frames, sequence counters — is tested with the
// CAN codec; fault injection over the plant in tests/sim.)
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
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
  robot::RneaModel<double> model;
  control::ControllerConfig<double> cfg;
  control::Controller<double> ctrl;
  sim::RigidPlant plant{desc, 2};
  hal::InProcessHal hal;
  std::uint32_t tick = 0;
  JointVec<double> last_cmd = JointVec<double>::Zero();
  JointVec<double> prev_cmd = JointVec<double>::Zero();  // the command before the last tick
  double max_rate_excess = 0.0;     // > 0: a command stepped more than its rate limit
  bool power_on = false;            // the last tick's TickOutput::power_stage_on
  control::TickOutput<double> out;  // the last tick's output, as the HAL gets it

  // zero_j1: the J1 counter value at joint angle 0 (the others read 0 there); the controller's
  // model is the nominal one unless given.
  explicit Rig(Method m = Method::kComplete, std::int64_t zero_j1 = 0,
               const robot::RneaModel<double>& controller_model =
                   robot::make_rnea_model<double>(robot::nominal()))
      : model(controller_model), cfg(make_cfg(m, zero_j1)), ctrl(cfg, model) {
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
    prev_cmd = ctrl.status().torque.command;
    out = ctrl.tick(in, hal);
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
  // One tick on the feedback of the arm at q, put there by whatever moves it (the plant is not
  // stepped): the measured motion is exactly the test's.
  const control::ControllerStatus<double>& feed(const JointVec<double>& q,
                                                control::TickInput in = {}) {
    plant.reset(q);
    in.encoder_raw = raw();
    return step(in, false);
  }
  // Boots, enables and holds at q on its feedback, no fault.
  void hold_at(const JointVec<double>& q, int ticks = 20) {
    feed(q);
    ASSERT_EQ(ctrl.enable(), Refusal::kNone);
    for (int i = 0; i < ticks; ++i)
      feed(q);
    ASSERT_EQ(ctrl.state(), State::kHolding);
    ASSERT_EQ(ctrl.status().fault_history, 0u);
  }
  bool has(Fault f) const { return (ctrl.status().faults & control::bits(f)) != 0u; }
};

// The joint angle the encoder gives for the arm at q_rad: q rounded to a motor count, as the
// plant's counters (zero offset 0) read it — what the controller can know of q.
double counted_rad(std::size_t j, double q_rad) {
  const robot::Drive& d = robot::nominal().drives[j];
  const double counts = q_rad * d.gear_ratio * d.encoder_counts_per_rev / (2.0 * M_PI);
  return static_cast<double>(std::llround(counts)) * (2.0 * M_PI) /
         (d.gear_ratio * d.encoder_counts_per_rev);
}

// Plausible measured motion of one joint, as an outside force would move the arm: the speed
// changes by at most accel·T a tick (inside the encoder check's allowance of four times the
// planning acceleration), and comes to rest through halving steps: a counter that stops dead
// from stuck_velocity_rad_s or more is a stuck encoder (kEncoderInvalid), and a stop at
// 50 rad/s² would end on a step of just that speed.
struct Motion {
  JointVec<double> q;
  std::size_t joint = 0;
  double accel_rad_s2 = 50.0;
  double v_rad_s = 0.0;
  void step(double v_target_rad_s) {
    const double dv = accel_rad_s2 * kTick_s;
    if (v_target_rad_s == 0.0 && std::abs(v_rad_s) <= 2.0 * dv) {
      v_rad_s = std::abs(v_rad_s) < 0.01 ? 0.0 : 0.5 * v_rad_s;
    } else {
      v_rad_s += std::clamp(v_target_rad_s - v_rad_s, -dv, dv);
    }
    q(static_cast<Eigen::Index>(joint)) += v_rad_s * kTick_s;
  }
  double q_joint() const { return q(static_cast<Eigen::Index>(joint)); }
};

// Brings the motion to rest, a tick of feedback each.
void come_to_rest(Rig& r, Motion& m) {
  do {
    m.step(0.0);
    r.feed(m.q);
  } while (m.v_rad_s != 0.0);
}

// Moves the motion's joint towards v_rad_s for `ticks` ticks, a tick of feedback each.
void move(Rig& r, Motion& m, double v_rad_s, int ticks) {
  for (int k = 0; k < ticks; ++k) {
    m.step(v_rad_s);
    r.feed(m.q);
  }
}

// The command one slew step nearer zero: a torque removal's ramp.
double toward_zero(double prev_Nm, double rate_Nm) {
  return prev_Nm > rate_Nm ? prev_Nm - rate_Nm : prev_Nm < -rate_Nm ? prev_Nm + rate_Nm : 0.0;
}

// Holding at pose() with J1 pushed 0.15 rad off the held point (the feedback plausible all the
// way): the hold's PD then commands several slew steps of torque on J1, so that a removal of
// the torque is a ramp of more than one tick — a power stage left on during it shows.
JointVec<double> loaded_hold(Rig& r) {
  r.hold_at(pose());
  Motion m{pose(), 0};
  while (m.q_joint() < pose()(0) + 0.15 - 0.003) {
    m.step(0.5);
    r.feed(m.q);
  }
  come_to_rest(r, m);
  for (int k = 0; k < 10; ++k)
    r.feed(m.q);
  EXPECT_EQ(r.ctrl.state(), State::kHolding);
  EXPECT_EQ(r.ctrl.status().fault_history, 0u);
  EXPECT_GT(std::abs(r.ctrl.status().torque.command(0)),
            2.0 * r.cfg.torque_rate_limit_Nm_per_tick(0))
      << "J1 must carry more than one slew step for the test to tell the categories apart";
  return m.q;
}

// Category 0 (docs/architecture.md, the fault table), in the tick the fault latches: that
// fault alone, the power stage off on the TickOutput — the drive's safe torque off: no torque
// reaches the arm whatever the command value (experiment.cpp applies the command only while
// the stage is on, the target image writes the flag to the drive's enable output, the CAN
// session sends "disable voltage") — and the command value on its ramp to zero (every joint,
// or those given: a NaN found in the output stage ramps its joint in that tick, the rest
// from the next).
void expect_category0_latched(const Rig& r, Fault f, std::uint8_t ramping_mask = 0x3F) {
  const auto& st = r.ctrl.status();
  EXPECT_EQ(st.state, State::kFault);
  EXPECT_EQ(st.faults, control::bits(f)) << "that fault alone";
  EXPECT_TRUE(st.fault_torque_off);
  EXPECT_FALSE(r.out.power_stage_on) << "category 0: the power stage off in the latch tick";
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto i = static_cast<Eigen::Index>(j);
    EXPECT_EQ(r.out.motor_torque_Nm[j], st.torque.command(i) / r.cfg.gear_ratio(i));
    if (((ramping_mask >> j) & 1u) != 0u) {
      EXPECT_EQ(st.torque.command(i),
                toward_zero(r.prev_cmd(i), r.cfg.torque_rate_limit_Nm_per_tick(i)))
          << "joint " << j + 1;
    }
  }
}

// Category 0 after the latch tick: the power stage stays off while the command ramps to zero
// at the slew rate (a quarter of the peak: four ticks at most) and after.
template <typename Tick>
void expect_category0_after(Rig& r, Tick&& tick) {
  for (int k = 1; k <= 8; ++k) {
    tick();
    const auto& st = r.ctrl.status();
    EXPECT_FALSE(r.out.power_stage_on) << "tick " << k << " after the latch";
    EXPECT_TRUE(st.fault_torque_off);
    for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(kNumJoints); ++i) {
      EXPECT_EQ(st.torque.command(i),
                toward_zero(r.prev_cmd(i), r.cfg.torque_rate_limit_Nm_per_tick(i)))
          << "joint " << i + 1 << ", tick " << k << " after the latch";
    }
    if (k >= 4) {
      EXPECT_TRUE(st.torque.command.isZero(0.0)) << "tick " << k << " after the latch";
    }
  }
}

// Category 1 (docs/architecture.md, the fault table), called in the tick the fault latched:
// that fault alone, the power stage on, and a controlled hold — G(q) on the measured state and
// PD to the position at the latch — for fault_hold_ticks from the latch tick on. Then, if the
// cause persists, the torque comes off: the command ramps to zero at the slew rate with the
// power stage still on, then the stage goes off; without a cause the hold goes on.
template <typename Tick>
void expect_category1(Rig& r, Fault f, bool cause_persists, Tick&& tick, int min_ramp_ticks = 0) {
  const auto& st = r.ctrl.status();
  ASSERT_EQ(st.state, State::kFault);
  ASSERT_EQ(st.faults, control::bits(f)) << "that fault alone";
  EXPECT_TRUE(r.out.power_stage_on) << "category 1: the power stage stays on";
  EXPECT_FALSE(st.fault_torque_off);
  const JointVec<double> q_latch = st.q_rad;
  robot::RneaData<double> data;
  for (std::uint32_t k = 1; k < r.cfg.fault_hold_ticks; ++k) {
    tick();
    ASSERT_EQ(st.faults, control::bits(f)) << "hold tick " << k;
    ASSERT_TRUE(r.out.power_stage_on) << "hold tick " << k;
    ASSERT_FALSE(st.fault_torque_off) << "hold tick " << k;
    const JointVec<double> g = robot::gravity(r.model, data, st.q_rad);
    ASSERT_LT((st.torque.feedforward - g).cwiseAbs().maxCoeff(), 1e-9) << "hold tick " << k;
    ASSERT_LT((st.error_rad - (q_latch - st.q_rad)).cwiseAbs().maxCoeff(), 1e-9)
        << "PD to the position at the latch, hold tick " << k;
  }
  tick();  // fault_hold_ticks after the latch
  EXPECT_EQ(st.fault_torque_off, cause_persists) << "torque off exactly when the cause persists";
  if (!cause_persists) {
    for (int k = 0; k < 300; ++k) {
      tick();
      ASSERT_TRUE(r.out.power_stage_on) << k << " ticks after the hold time";
      ASSERT_FALSE(st.fault_torque_off) << k << " ticks after the hold time";
    }
    return;
  }
  ASSERT_FALSE(r.prev_cmd.isZero(0.0)) << "the hold had torque to ramp down";
  int ramp_ticks = 0;
  for (int k = 0; k < 8; ++k) {
    for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(kNumJoints); ++i) {
      EXPECT_EQ(st.torque.command(i),
                toward_zero(r.prev_cmd(i), r.cfg.torque_rate_limit_Nm_per_tick(i)))
          << "joint " << i + 1 << ", ramp tick " << k;
    }
    EXPECT_EQ(r.out.power_stage_on, !st.torque.command.isZero(0.0))
        << "on while the command ramps, off once it is zero; ramp tick " << k;
    if (!st.torque.command.isZero(0.0))
      ++ramp_ticks;
    tick();
  }
  EXPECT_GE(ramp_ticks, min_ramp_ticks);
  EXPECT_LE(ramp_ticks, 3) << "a quarter of the peak a tick: zero in the fourth at the latest";
  EXPECT_FALSE(r.out.power_stage_on);
}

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
  // Held on the estimate frozen at the latch: 1.7e-5 rad measured, bound with a margin of 3.
  std::printf("[safety] watchdog hold: drift %.2e rad until torque off\n", drift);
  EXPECT_LE(drift, 5e-5);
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
  // Held on the feedback that comes: 2.5e-7 rad measured, bound with a margin of 4.
  std::printf("[safety] hold on lossy feedback: drift %.2e rad\n", drift);
  EXPECT_LE(drift, 1e-6);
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

// Two implausible readings in a row: the first is rejected and coasted over, the second
// latches kEncoderInvalid — category 0 on that tick's output.
TEST(Safety, PersistentEncoderJumpLatchesInTheSecondTickWithCategory0) {
  Rig r(Method::kGravity);
  const JointVec<double> q = loaded_hold(r);
  control::TickInput in;
  auto jumped = [&] {
    r.plant.reset(q);
    in.encoder_raw = r.raw();
    in.encoder_raw[2] += 200'000u;  // the counter jumped and stays off
    r.step(in, false);
  };
  jumped();
  EXPECT_EQ(r.ctrl.state(), State::kHolding) << "one implausible reading is coasted over";
  EXPECT_TRUE(r.out.power_stage_on);
  jumped();
  expect_category0_latched(r, Fault::kEncoderInvalid);
  expect_category0_after(r, jumped);
}

// The encoder interface reports a read error: category 0 in that very tick; the fault stays
// latched when the reads work again, and clears only by command.
TEST(Safety, EncoderReadErrorIsCategory0InItsTick) {
  Rig r(Method::kGravity);
  const JointVec<double> q = loaded_hold(r);
  control::TickInput bad;
  bad.encoder_read_ok = false;
  r.feed(q, bad);
  expect_category0_latched(r, Fault::kEncoderInvalid);
  expect_category0_after(r, [&] { r.feed(q, bad); });
  EXPECT_EQ(r.ctrl.clear_fault(), Refusal::kCauseActive) << "the read still fails";
  r.feed(q);
  EXPECT_EQ(r.ctrl.state(), State::kFault);
  EXPECT_FALSE(r.out.power_stage_on);
  EXPECT_EQ(r.ctrl.clear_fault(), Refusal::kNone);
  EXPECT_EQ(r.ctrl.state(), State::kDisabled);
}

// A counter that stops dead while its joint moves (J4 at 0.5 rad/s): stuck, flagged in the
// second repeated reading, category 0 in that tick.
TEST(Safety, StuckCounterOfAMovingJointIsCategory0InTheSecondRepeatedReading) {
  Rig r(Method::kGravity);
  const JointVec<double> q = loaded_hold(r);
  Motion m{q, 3};
  move(r, m, 0.5, 40);
  ASSERT_EQ(r.ctrl.state(), State::kHolding);
  ASSERT_EQ(r.ctrl.status().fault_history, 0u);
  r.feed(m.q);  // the first repeated reading: a plausible stop
  EXPECT_EQ(r.ctrl.state(), State::kHolding);
  r.feed(m.q);
  expect_category0_latched(r, Fault::kEncoderInvalid);
  expect_category0_after(r, [&] { r.feed(m.q); });
}

// The same dead stop after a disable is the holding brakes closing, not a stuck counter (seen
// over vcan: a client's disable landed while J5 still moved, the brakes stopped it dead from
// 3.6 rad/s, category 0 latched and the next enable was refused). J4 goes on at 0.5 rad/s while
// the torque ramps down, then stops dead: no fault, and the arm can be enabled again and held.
TEST(Safety, ADeadStopByTheBrakesAfterADisableIsNoStuckEncoder) {
  Rig r(Method::kGravity);
  const JointVec<double> q = loaded_hold(r);
  Motion m{q, 3};
  move(r, m, 0.5, 40);
  ASSERT_EQ(r.ctrl.state(), State::kHolding);
  ASSERT_EQ(r.ctrl.disable(), Refusal::kNone);
  move(r, m, 0.5, 5);
  for (int k = 0; k < 50; ++k)
    r.feed(m.q);  // the brakes hold it
  EXPECT_EQ(r.ctrl.state(), State::kDisabled);
  EXPECT_EQ(r.ctrl.status().fault_history, 0u);
  ASSERT_EQ(r.ctrl.enable(), Refusal::kNone);
  for (int k = 0; k < 20; ++k)
    r.feed(m.q);
  EXPECT_EQ(r.ctrl.state(), State::kHolding);
  EXPECT_EQ(r.ctrl.status().fault_history, 0u);
  // And the check is armed again under torque: J4 moves, its counter stops dead.
  move(r, m, 0.5, 40);
  ASSERT_EQ(r.ctrl.status().fault_history, 0u);
  r.feed(m.q);
  r.feed(m.q);
  expect_category0_latched(r, Fault::kEncoderInvalid);
}

// A NaN reaching the torque sum (a corrupt friction parameter, evaluated only by the complete
// method): kNonFinite in the tick the switch to complete first evaluates it, category 0 there.
TEST(Safety, NonFiniteTorqueIsCategory0InItsTick) {
  robot::RneaModel<double> bad = robot::make_rnea_model<double>(robot::nominal());
  bad.viscous_Nms_per_rad(0) = std::numeric_limits<double>::quiet_NaN();
  Rig r(Method::kGravity, 0, bad);
  const JointVec<double> q = loaded_hold(r);  // gravity alone: the NaN is never evaluated
  ASSERT_EQ(r.ctrl.set_method(Method::kComplete), Refusal::kNone);
  r.feed(q);
  // J1's sum is the NaN: replaced by zero and ramped in this tick; the other joints' commands
  // of this tick were already taken, they ramp from the next (the power stage is off anyway).
  expect_category0_latched(r, Fault::kNonFinite, 0x01);
  expect_category0_after(r, [&] { r.feed(q); });
}

TEST(Safety, StuckEncoderOnAMovingJointLatchesInTheSecondRepeatedReading) {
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
  // The plant moved after the last tick: the loop's first reading is a fresh step, the second
  // repeats it (a plausible stop), the third is the second repeated reading: stuck.
  EXPECT_EQ(ticks, 3);
  EXPECT_EQ(r.ctrl.status().faults, control::bits(Fault::kEncoderInvalid));
}

// J1 speeds up at 5 rad/s² to 1.5 rad/s, then keeps it: `push(r, n)` queues the next n points.
struct J1Ramp {
  JointVec<double> q;
  double v_rad_s = 0.0;
  void push(Rig& r, int n) {
    for (int k = 0; k < n; ++k) {
      traj::QueuedPoint p;
      v_rad_s = std::min(1.5, v_rad_s + 5.0 * kTick_s);
      q(0) += v_rad_s * kTick_s;
      ASSERT_EQ(traj::rad_to_q28(q, p.q_q28), traj::AngleStatus::kOk);
      ASSERT_EQ(r.ctrl.queue().push(p), traj::RingStatus::kOk);
    }
  }
};

// Enabled, then tracking J1's ramp for 400 ticks with the queue kept 100 points ahead (also
// through a gap that follows).
static void track_j1_ramp(Rig& r, J1Ramp& ramp) {
  r.enable_and_settle();
  ramp.push(r, 1);
  ASSERT_EQ(r.ctrl.start(), Refusal::kNone);
  ramp.push(r, 100);
  for (int i = 0; i < 400; ++i) {
    ramp.push(r, 1);
    r.step();
  }
}

// A gap beyond the watchdog while J1 moves, during which the joint stops (the drive's quick
// stop holds it): the true readings after the gap must not be taken for glitches — no
// kEncoderInvalid (category 0 would drop the arm), the watchdog alone, latched at T_wd + 1.
// Seen over vcan: the reading after the re-reference was judged against the gap's mean speed.
TEST(Safety, TrueReadingsAfterAGapBeyondTheWatchdogAreNotAnEncoderFault) {
  Rig r(Method::kComplete);
  J1Ramp ramp{pose()};
  track_j1_ramp(r, ramp);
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

// Finding 1 of docs/reliability.md on the controller alone: through a feedback gap the estimate
// coasts at the last speed for the T_wd ticks the watchdog tolerates, and stops where it is in
// the tick the watchdog latches (extrapolating on, the hold's PD would chase a position running
// away at the speed of the latch). J1 at 1.5 rad/s: its estimate moves by the last step in each
// of the first T_wd gap ticks and not at all in the 15 after.
TEST(Safety, TheEstimateStopsCoastingInTheTickTheWatchdogLatches) {
  Rig r(Method::kComplete);
  J1Ramp ramp{pose()};
  track_j1_ramp(r, ramp);
  ASSERT_EQ(r.ctrl.state(), State::kTracking);
  const auto before = r.raw();
  r.step();
  const std::int32_t step = static_cast<std::int32_t>(r.raw()[0] - before[0]);
  ASSERT_GT(std::abs(step), 10);  // J1 really moves
  const std::uint32_t wd = r.cfg.watchdog_ticks;
  control::TickInput stale;
  stale.feedback_fresh = false;
  stale.encoder_raw = r.raw();
  double q_prev = r.ctrl.status().q_rad(0);
  const double coast_rad = r.ctrl.status().qd_rad_s(0) * kTick_s;  // the last step, as an angle
  ASSERT_GT(std::abs(coast_rad), 1e-3);
  for (std::uint32_t k = 1; k <= wd + 15; ++k) {
    const double q = r.step(stale, false).q_rad(0);
    EXPECT_EQ(r.has(Fault::kWatchdog), k > wd) << "gap tick " << k;
    if (k <= wd) {
      // The same counts a tick: equal to the Q3.28 rounding (2^-28 rad), bound two steps.
      EXPECT_NEAR(q - q_prev, coast_rad, std::ldexp(2.0, -28)) << "coasting, gap tick " << k;
    } else {
      EXPECT_EQ(q, q_prev) << "stopped once latched, gap tick " << k;
    }
    q_prev = q;
  }
}

// A gap shorter than the watchdog, coasted through at the last speed, while the joint really
// slowed down (a drive's quick stop, a collision): the first reading after it corrects the
// estimate by many ticks' worth of motion at once. That correction is not motion: the speed is
// the mean over the gap, so it trips no velocity limit and kicks no D term.
TEST(Safety, ACorrectionAfterACoastedGapIsNotSpeed) {
  Rig r(Method::kComplete);
  J1Ramp ramp{pose()};
  track_j1_ramp(r, ramp);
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
    ramp.push(r, 1);
    r.step(stale, false);
  }
  // The joint moved on for 3 ticks and stopped; the estimate coasted 13 ticks at the old speed.
  auto back = at_gap;
  back[0] += static_cast<std::uint32_t>(3 * step);
  control::TickInput in;
  in.encoder_raw = back;
  ramp.push(r, 1);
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

// ---- Limits on the measured state: the arm pushed past each bound with plausible feedback, so
// that nothing but the limit under test can trip, latched in the tick the measured value first
// passes its bound. ----

// Pushes joint j from where the rig holds at 0.5 rad/s in `side`'s sense until the measured
// angle passes `bound` (a tick each), checking every tick before: no fault, still holding.
// Returns with the tick that passed it just run; `passed` tells whether it did.
void push_past(Rig& r, Motion& m, int side, double bound, bool& passed) {
  passed = false;
  for (int k = 0; k < 2000 && !passed; ++k) {
    m.step(side * 0.5);
    const double q_meas = counted_rad(m.joint, m.q_joint());
    passed = side < 0 ? q_meas < bound : q_meas > bound;
    // 1 µrad clear of the bound: the tick is unambiguous despite the Q3.28 rounding.
    ASSERT_GT(std::abs(q_meas - bound), 1e-6) << "move the start: the bound is hit too closely";
    r.feed(m.q);
    if (!passed) {
      ASSERT_EQ(r.ctrl.state(), State::kHolding) << "tick " << k << ", measured " << q_meas;
      ASSERT_EQ(r.ctrl.status().fault_history, 0u) << "tick " << k << ", measured " << q_meas;
    }
  }
}

// Measured position beyond Table 1 ± position_margin_rad (2°), every joint and side: the arm
// pushed smoothly past the bound from a hold 0.01 rad inside Table 1 latches kPositionLimit
// alone in the tick the measured angle first passes it; clear-fault is refused while the
// joint is outside, accepted once it is back inside.
TEST(Safety, MeasuredPositionPastTheLimitLatchesThePositionLimitAloneOnEveryJointAndSide) {
  const robot::Description& d = robot::nominal();
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    for (const int side : {-1, 1}) {
      SCOPED_TRACE(::testing::Message() << "joint " << j + 1 << (side < 0 ? " min" : " max"));
      Rig r(Method::kGravity);
      const auto i = static_cast<Eigen::Index>(j);
      EXPECT_EQ(r.cfg.position_margin_rad(i), 0.035);
      const double edge = side < 0 ? d.q_min_rad(i) : d.q_max_rad(i);
      const double bound = edge + side * r.cfg.position_margin_rad(i);
      JointVec<double> q = pose();
      q(i) = edge - side * 0.01;
      r.hold_at(q);
      Motion m{q, j};
      bool passed = false;
      ASSERT_NO_FATAL_FAILURE(push_past(r, m, side, bound, passed));
      ASSERT_TRUE(passed);
      EXPECT_EQ(r.ctrl.state(), State::kFault);
      EXPECT_EQ(r.ctrl.status().faults, control::bits(Fault::kPositionLimit));
      come_to_rest(r, m);  // outside still
      EXPECT_EQ(r.ctrl.status().fault_history, control::bits(Fault::kPositionLimit));
      EXPECT_EQ(r.ctrl.clear_fault(), Refusal::kCauseActive) << "the joint is outside";
      EXPECT_EQ(r.ctrl.state(), State::kFault);
      // Back inside Table 1 (pushed back the other way), at rest there.
      while (side * (counted_rad(j, m.q_joint()) - edge) > -0.005) {
        m.step(-side * 0.5);
        r.feed(m.q);
      }
      come_to_rest(r, m);
      EXPECT_EQ(r.ctrl.status().fault_history, control::bits(Fault::kPositionLimit));
      EXPECT_EQ(r.ctrl.clear_fault(), Refusal::kNone) << "back inside";
      EXPECT_EQ(r.ctrl.state(), State::kDisabled);
    }
  }
}

// Measured speed above max_velocity_rad_s (1.2·q̇_max), every joint and sense: the joint
// accelerated at 1000 rad/s² (within the encoder check) from a hold latches kVelocityLimit
// alone in the tick the measured speed first exceeds it. The fault has no lasting cause (the
// fault table): clear-fault is accepted once the joint is at rest again.
TEST(Safety, MeasuredSpeedAboveTheLimitLatchesTheVelocityLimitAloneOnEveryJointAndSense) {
  const robot::Description& d = robot::nominal();
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    for (const int sense : {-1, 1}) {
      SCOPED_TRACE(::testing::Message() << "joint " << j + 1 << (sense < 0 ? " -" : " +"));
      Rig r(Method::kGravity);
      const auto i = static_cast<Eigen::Index>(j);
      const double limit = r.cfg.max_velocity_rad_s(i);
      EXPECT_EQ(limit, 1.2 * d.qd_max_rad_s(i));
      r.hold_at(pose());
      Motion m{pose(), j, 1000.0};
      bool passed = false;
      for (int k = 0; k < 100 && !passed; ++k) {
        const double before = counted_rad(j, m.q_joint());
        m.step(sense * 2.0 * limit);
        const double v_meas = (counted_rad(j, m.q_joint()) - before) / kTick_s;
        passed = std::abs(v_meas) > limit;
        ASSERT_GT(std::abs(std::abs(v_meas) - limit), 1e-3) << "the bound is hit too closely";
        r.feed(m.q);
        if (!passed) {
          ASSERT_EQ(r.ctrl.state(), State::kHolding) << "tick " << k << ", speed " << v_meas;
          ASSERT_EQ(r.ctrl.status().fault_history, 0u) << "tick " << k << ", speed " << v_meas;
        }
      }
      ASSERT_TRUE(passed);
      EXPECT_EQ(r.ctrl.state(), State::kFault);
      EXPECT_EQ(r.ctrl.status().faults, control::bits(Fault::kVelocityLimit));
      come_to_rest(r, m);
      EXPECT_EQ(r.ctrl.status().fault_history, control::bits(Fault::kVelocityLimit));
      EXPECT_EQ(r.ctrl.clear_fault(), Refusal::kNone);
      EXPECT_EQ(r.ctrl.state(), State::kDisabled);
    }
  }
}

// Following error |q* − q| above max_following_error_rad (0.2 rad, docs/reliability.md), every
// joint and sign: the arm pushed away from its hold at 0.5 rad/s latches kFollowingError alone
// in the tick the error first exceeds the bound.
TEST(Safety, FollowingErrorLatchesAloneInTheTickItPassesItsBoundOnEveryJointAndSign) {
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    for (const int sign : {-1, 1}) {
      SCOPED_TRACE(::testing::Message() << "joint " << j + 1 << (sign < 0 ? " -" : " +"));
      Rig r(Method::kGravity);
      const auto i = static_cast<Eigen::Index>(j);
      const double bound = r.cfg.max_following_error_rad(i);
      EXPECT_EQ(bound, 0.2);
      r.hold_at(pose());
      const double held = counted_rad(j, pose()(i));
      Motion m{pose(), j};
      // e = q* − q: the arm pushed in −sign's sense makes an error of sign `sign`.
      bool passed = false;
      ASSERT_NO_FATAL_FAILURE(push_past(r, m, -sign, held - sign * bound, passed));
      ASSERT_TRUE(passed);
      EXPECT_EQ(r.ctrl.state(), State::kFault);
      EXPECT_EQ(r.ctrl.status().faults, control::bits(Fault::kFollowingError));
    }
  }
}

// ---- Category 1 (docs/architecture.md, the fault table), one test per fault: the latch
// tick's output, the hold, and its end. ----

TEST(Safety, WatchdogIsCategory1HoldThenTorqueOffWhileFeedbackStaysMissing) {
  Rig r(Method::kGravity);
  r.hold_at(pose());
  control::TickInput stale;
  stale.feedback_fresh = false;
  for (std::uint32_t k = 1; k <= r.cfg.watchdog_ticks; ++k) {
    r.feed(pose(), stale);
    ASSERT_EQ(r.ctrl.state(), State::kHolding) << "stale tick " << k;
  }
  r.feed(pose(), stale);  // T_wd + 1
  expect_category1(r, Fault::kWatchdog, true, [&] { r.feed(pose(), stale); });
}

TEST(Safety, DriveFaultIsCategory1HoldThenTorqueOffWhileTheDriveStaysInFault) {
  Rig r(Method::kGravity);
  r.hold_at(pose());
  control::TickInput drive_fault;
  drive_fault.drive_fault = true;
  r.feed(pose(), drive_fault);
  // Unheld by its drive, J1 is pushed 0.1 rad off during the hold (rest to rest over 200
  // ticks): the hold's PD then carries several slew steps, so its torque removal is a ramp
  // with the power stage on.
  int k = 0;
  JointVec<double> q = pose();
  expect_category1(
      r, Fault::kDriveFault, true,
      [&] {
        if (++k <= 200)
          q(0) = pose()(0) + 0.1 * 0.5 * (1.0 - std::cos(M_PI * k / 200.0));
        r.feed(q, drive_fault);
      },
      2);
}

TEST(Safety, PositionLimitIsCategory1HoldThenTorqueOffWhileOutside) {
  Rig r(Method::kGravity);
  JointVec<double> q = pose();
  const double bound = robot::nominal().q_min_rad(4) - r.cfg.position_margin_rad(4);
  q(4) = robot::nominal().q_min_rad(4) + 0.01;
  r.hold_at(q);
  Motion m{q, 4};
  bool passed = false;
  ASSERT_NO_FATAL_FAILURE(push_past(r, m, -1, bound, passed));
  ASSERT_TRUE(passed);
  expect_category1(r, Fault::kPositionLimit, true, [&] {
    m.step(0.0);  // the joint comes to rest outside
    r.feed(m.q);
  });
}

TEST(Safety, VelocityLimitIsCategory1HoldThatGoesOn) {
  Rig r(Method::kGravity);
  r.hold_at(pose());
  Motion m{pose(), 0, 1000.0};
  while (r.ctrl.state() == State::kHolding) {
    m.step(2.0 * r.cfg.max_velocity_rad_s(0));
    r.feed(m.q);
  }
  expect_category1(r, Fault::kVelocityLimit, false, [&] {
    m.step(0.0);  // the joint comes to rest under the hold
    r.feed(m.q);
  });
}

TEST(Safety, FollowingErrorIsCategory1HoldThatGoesOn) {
  Rig r(Method::kGravity);
  r.hold_at(pose());
  Motion m{pose(), 1};
  bool passed = false;
  ASSERT_NO_FATAL_FAILURE(
      push_past(r, m, 1, counted_rad(1, pose()(1)) + r.cfg.max_following_error_rad(1), passed));
  ASSERT_TRUE(passed);
  expect_category1(r, Fault::kFollowingError, false, [&] {
    m.step(0.0);
    r.feed(m.q);
  });
}

// Points queued at the held point, as a trajectory whose last point never comes: the tick
// after the N-th point has nothing to pop.
TEST(Safety, QueueUnderflowIsCategory1HoldThatGoesOnAtTheTickAfterTheLastPoint) {
  Rig r(Method::kGravity);
  r.hold_at(pose());
  traj::QueuedPoint p;
  ASSERT_EQ(traj::rad_to_q28(r.ctrl.status().q_rad, p.q_q28), traj::AngleStatus::kOk);
  constexpr int kPoints = 30;
  for (int k = 0; k < kPoints; ++k)
    ASSERT_EQ(r.ctrl.queue().push(p), traj::RingStatus::kOk);
  ASSERT_EQ(r.ctrl.start(), Refusal::kNone);
  for (int k = 1; k <= kPoints; ++k) {
    r.feed(pose());
    ASSERT_EQ(r.ctrl.state(), State::kTracking) << "tick " << k;
  }
  r.feed(pose());
  expect_category1(r, Fault::kQueueUnderflow, false, [&] { r.feed(pose()); });
}

// A queued point outside Table 1 (J3 below its minimum) is refused in the tick it is popped.
TEST(Safety, ReferenceInvalidIsCategory1HoldThatGoesOnInTheTickThePointIsPopped) {
  Rig r(Method::kGravity);
  r.hold_at(pose());
  traj::QueuedPoint p;
  ASSERT_EQ(traj::rad_to_q28(r.ctrl.status().q_rad, p.q_q28), traj::AngleStatus::kOk);
  constexpr int kBad = 20;  // 0-based: popped in the 21st tick after start
  for (int k = 0; k < 40; ++k) {
    traj::QueuedPoint pk = p;
    if (k == kBad) {
      JointVec<double> q = r.ctrl.status().q_rad;
      q(2) = robot::nominal().q_min_rad(2) - 0.01;
      ASSERT_EQ(traj::rad_to_q28(q, pk.q_q28), traj::AngleStatus::kOk);
    }
    pk.last = k == 39;
    ASSERT_EQ(r.ctrl.queue().push(pk), traj::RingStatus::kOk);
  }
  ASSERT_EQ(r.ctrl.start(), Refusal::kNone);
  for (int k = 1; k <= kBad; ++k) {
    r.feed(pose());
    ASSERT_EQ(r.ctrl.state(), State::kTracking) << "tick " << k;
  }
  r.feed(pose());
  expect_category1(r, Fault::kReferenceInvalid, false, [&] { r.feed(pose()); });
}

// ---- Slew limit ----

// A gain change while holding takes effect at once (the fault table: set gains accepted in
// holding): with J1 and J2 held 0.12 rad off their held points, switching from the weakest
// gains the bounds allow with torque on (Kp at its minimum, Kd = Kp·T) to the placed ones steps
// the PD demand by (Kp − Kp_min)·e (down on J1, up on J2). The command moves towards it by
// exactly the documented slew bound — a quarter of the peak joint torque — a tick, counted,
// until it is within one step, then lands on the demand.
TEST(Safety, ATorqueStepIsSlewedByExactlyAQuarterOfThePeakATick) {
  Rig r(Method::kGravity);
  const control::Gains<double> placed = r.cfg.gains;
  r.hold_at(pose());
  control::Gains<double> weak;  // little PD while pushed (zero gains are refused with torque on)
  weak.kp_Nm_per_rad = r.cfg.gain_bounds.kp_min_Nm_per_rad;
  weak.kd_Nms_per_rad = weak.kp_Nm_per_rad * kTick_s;
  ASSERT_EQ(r.ctrl.set_gains(weak), Refusal::kNone);
  JointVec<double> q = pose();
  for (int k = 1; k <= 200; ++k) {  // rest to rest over 200 ticks: a cosine blend
    const double s = 0.5 * (1.0 - std::cos(M_PI * k / 200.0));
    q(0) = pose()(0) + 0.12 * s;
    q(1) = pose()(1) - 0.12 * s;
    r.feed(q);
  }
  for (int k = 0; k < 5; ++k)
    r.feed(q);
  ASSERT_EQ(r.ctrl.state(), State::kHolding);
  ASSERT_EQ(r.ctrl.status().fault_history, 0u);
  ASSERT_EQ(r.ctrl.set_gains(placed), Refusal::kNone);
  const std::uint32_t limited_before = r.ctrl.status().rate_limited_ticks;
  std::array<int, 2> slewed{};
  std::array<double, 2> demand{};
  for (int k = 0; k < 10; ++k) {
    const auto& st = r.feed(q);
    if (k == 0) {
      EXPECT_LT(st.torque.command(0), r.prev_cmd(0)) << "J1 pushed up: its command steps down";
      EXPECT_GT(st.torque.command(1), r.prev_cmd(1)) << "J2 pushed down: its command steps up";
    }
    for (Eigen::Index i = 0; i < 2; ++i) {
      const auto& dr = robot::nominal().drives[static_cast<std::size_t>(i)];
      const double rate = 0.25 * dr.peak_joint_torque_Nm();  // docs/architecture.md, Output
      demand[i] = std::clamp(st.torque.pd(i) + st.torque.feedforward(i), -dr.peak_joint_torque_Nm(),
                             dr.peak_joint_torque_Nm());
      const double step = st.torque.command(i) - r.prev_cmd(i);
      const double wanted = demand[i] - r.prev_cmd(i);
      if (std::abs(wanted) > rate) {
        EXPECT_NEAR(step, std::copysign(rate, wanted), 1e-9 * rate)
            << "joint " << i + 1 << ", tick " << k << " after the gain change";
        ++slewed[static_cast<std::size_t>(i)];
      } else {
        EXPECT_EQ(st.torque.command(i), demand[i]) << "joint " << i + 1 << ", tick " << k;
      }
    }
  }
  EXPECT_GE(slewed[0], 2) << "the step was several slew bounds";
  EXPECT_GE(slewed[1], 2);
  EXPECT_EQ(r.ctrl.status().rate_limited_ticks - limited_before,
            static_cast<std::uint32_t>(std::max(slewed[0], slewed[1])));
  EXPECT_LE(r.max_rate_excess, 1e-9);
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
