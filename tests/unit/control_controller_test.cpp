// The controller tick against the in-process rigid plant (perfect model), and its commands.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/hal/inproc.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/sim/rigid_plant.hpp"

using namespace ffdrive;
using control::Method;
using control::Refusal;
using control::State;

namespace {

constexpr double kPi = 3.14159265358979323846;

// A pose away from singularities, arm forward and bent (inside Table 1).
JointVec<double> test_pose() {
  JointVec<double> q;
  q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  return q;
}

struct Loop {
  const robot::Description& desc = robot::nominal();
  robot::RneaModel<double> model = robot::make_rnea_model<double>(desc);
  control::Controller<double> ctrl;
  sim::RigidPlant plant{desc};
  hal::InProcessHal hal;
  std::uint32_t tick = 0;

  explicit Loop(Method m)
      : ctrl(control::make_config<double>(desc, control::place_gains<double>(desc, test_pose()), m),
             model) {}

  // One lockstep tick: encoders in, controller, torque to the plant, plant advances 1 ms.
  const control::ControllerStatus<double>& step() {
    control::TickInput in;
    in.tick = tick++;
    in.encoder_raw = plant.encoder_raw();
    hal.cycles += 100;
    const auto& out = ctrl.tick(in, hal);
    JointVec<double> tau;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      tau(static_cast<Eigen::Index>(j)) = out.motor_torque_Nm[j] * desc.drives[j].gear_ratio;
    }
    plant.advance(tau);
    return ctrl.status();
  }
  void run(int ticks) {
    for (int i = 0; i < ticks; ++i)
      step();
  }
};

double counts_per_rad(const robot::Drive& d) {
  return d.gear_ratio * d.encoder_counts_per_rev / (2.0 * kPi);
}

}  // namespace

TEST(Controller, BootsToDisabledOnFirstValidEncoderRead) {
  Loop l(Method::kGravity);
  EXPECT_EQ(l.ctrl.state(), State::kBoot);
  l.plant.reset(test_pose());
  l.step();
  EXPECT_EQ(l.ctrl.state(), State::kDisabled);
  EXPECT_FALSE(l.ctrl.tick(control::TickInput{}, l.hal).power_stage_on);
}

// Holding a pose against gravity: gravity and complete hold within one encoder count; pd sags
// by G/Kp per joint.
class Hold : public ::testing::TestWithParam<Method> {};

TEST_P(Hold, SteadyStateAgainstGravity) {
  Loop l(GetParam());
  l.plant.reset(test_pose());
  l.step();
  ASSERT_EQ(l.ctrl.enable(), Refusal::kNone);
  l.run(3000);
  const auto& st = l.ctrl.status();
  ASSERT_EQ(st.state, State::kHolding);
  robot::RneaData<double> data;
  const JointVec<double> g = robot::gravity(l.model, data, l.plant.q());
  for (Eigen::Index j = 0; j < 6; ++j) {
    const double err = test_pose()(j) - l.plant.q()(j);
    const double count = 1.0 / counts_per_rad(l.desc.drives[static_cast<std::size_t>(j)]);
    if (GetParam() == Method::kPd) {
      // At rest Kp·e = G(q): the sag predicted from the gains and the gravity torque.
      const double predicted = g(j) / l.ctrl.config().gains.kp_Nm_per_rad(j);
      EXPECT_NEAR(err, predicted, std::abs(predicted) * 0.02 + 2.0 * count) << "joint " << j;
    } else {
      EXPECT_LE(std::abs(err), count) << "joint " << j;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Methods, Hold,
                         ::testing::Values(Method::kPd, Method::kGravity, Method::kComplete));

namespace {

// A smooth joint-space move (quintic blend) of `ticks` points from `a` to `a + delta`.
std::vector<traj::QueuedPoint> quintic_move(const JointVec<double>& a,
                                            const JointVec<double>& delta, int ticks) {
  std::vector<traj::QueuedPoint> pts;
  for (int k = 0; k < ticks; ++k) {
    const double s = static_cast<double>(k) / (ticks - 1);
    const double b = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
    traj::QueuedPoint p;
    EXPECT_EQ(traj::rad_to_q28(JointVec<double>(a + b * delta), p.q_q28), traj::AngleStatus::kOk);
    p.last = k == ticks - 1;
    pts.push_back(p);
  }
  return pts;
}

// Feeds the queue as space frees up, like the planner thread would.
struct Feeder {
  std::vector<traj::QueuedPoint> pts;
  std::size_t next = 0;
  template <typename Q>
  void fill(Q& q) {
    while (next < pts.size() && q.push(pts[next]) == traj::RingStatus::kOk)
      ++next;
  }
};

JointVec<double> move_delta() {
  JointVec<double> d;
  d << 0.4, -0.3, 0.35, 0.5, 0.4, -0.6;
  return d;
}

}  // namespace

TEST(Controller, RefusesEveryIllegalCommandWithItsCode) {
  Loop l(Method::kGravity);
  l.plant.reset(test_pose());
  // Boot: nothing but internal progress is legal.
  EXPECT_EQ(l.ctrl.enable(), Refusal::kWrongState);
  EXPECT_EQ(l.ctrl.start(), Refusal::kWrongState);
  EXPECT_EQ(l.ctrl.clear_fault(), Refusal::kWrongState);
  l.step();
  ASSERT_EQ(l.ctrl.state(), State::kDisabled);
  // Disabled.
  EXPECT_EQ(l.ctrl.disable(), Refusal::kWrongState);
  EXPECT_EQ(l.ctrl.start(), Refusal::kWrongState);
  EXPECT_EQ(l.ctrl.stop(), Refusal::kWrongState);
  EXPECT_EQ(l.ctrl.set_method(Method::kComplete), Refusal::kNone);
  EXPECT_EQ(l.ctrl.set_method(static_cast<Method>(7)), Refusal::kBadArgument);
  control::Gains<double> bad = l.ctrl.config().gains;
  bad.kp_Nm_per_rad(2) = -1.0;
  EXPECT_EQ(l.ctrl.set_gains(bad), Refusal::kBadArgument);
  bad.kp_Nm_per_rad(2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(l.ctrl.set_gains(bad), Refusal::kBadArgument);
  EXPECT_EQ(l.ctrl.config().gains.kp_Nm_per_rad(2),
            control::place_gains<double>(l.desc, test_pose()).kp_Nm_per_rad(2))
      << "a refused gain set must leave the old gains in force";
  // Holding.
  ASSERT_EQ(l.ctrl.enable(), Refusal::kNone);
  EXPECT_EQ(l.ctrl.enable(), Refusal::kWrongState);
  EXPECT_EQ(l.ctrl.stop(), Refusal::kWrongState);
  EXPECT_EQ(l.ctrl.start(), Refusal::kNoTrajectory);
  // A trajectory that does not begin where the arm is held.
  JointVec<double> far = test_pose();
  far(1) += 0.05;
  Feeder f{quintic_move(far, move_delta(), 50)};
  f.fill(l.ctrl.queue());
  EXPECT_EQ(l.ctrl.start(), Refusal::kStartTooFar);
  EXPECT_EQ(l.ctrl.state(), State::kHolding);
  EXPECT_GE(l.ctrl.status().refused_commands, 10u);
}

TEST(Controller, TracksAMoveThenHoldsItsLastPoint) {
  Loop l(Method::kComplete);
  l.plant.reset(test_pose());
  l.step();
  ASSERT_EQ(l.ctrl.enable(), Refusal::kNone);
  l.run(10);
  Feeder f{quintic_move(test_pose(), move_delta(), 600)};
  f.fill(l.ctrl.queue());
  ASSERT_EQ(l.ctrl.start(), Refusal::kNone);
  EXPECT_EQ(l.ctrl.state(), State::kTracking);
  EXPECT_EQ(l.ctrl.set_method(Method::kPd), Refusal::kWrongState);
  EXPECT_EQ(l.ctrl.set_gains(l.ctrl.config().gains), Refusal::kWrongState);
  EXPECT_EQ(l.ctrl.enable(), Refusal::kWrongState);
  int ticks = 0;
  double max_err = 0.0;
  while (l.ctrl.state() == State::kTracking && ticks < 2000) {
    f.fill(l.ctrl.queue());
    const auto& st = l.step();
    max_err = std::max(max_err, st.error_rad.cwiseAbs().maxCoeff());
    ++ticks;
  }
  EXPECT_EQ(l.ctrl.state(), State::kHolding);
  // N points take N + 2 ticks (the 2-tick lookahead of the difference window).
  EXPECT_EQ(ticks, 600 + 2);
  EXPECT_LT(max_err, 1e-3);
  // The smooth-sign friction creeps the wrist in slowly (eps-zone damping vs a soft Kp).
  l.run(4000);
  const JointVec<double> end = test_pose() + move_delta();
  EXPECT_LT((l.plant.q() - end).cwiseAbs().maxCoeff(), 1e-5);
}

TEST(Controller, StopDeceleratesAlongThePathAndHolds) {
  Loop l(Method::kComplete);
  l.plant.reset(test_pose());
  l.step();
  ASSERT_EQ(l.ctrl.enable(), Refusal::kNone);
  Feeder f{quintic_move(test_pose(), move_delta(), 1000)};
  f.fill(l.ctrl.queue());
  ASSERT_EQ(l.ctrl.start(), Refusal::kNone);
  for (int i = 0; i < 400; ++i) {
    f.fill(l.ctrl.queue());
    l.step();
  }
  const JointVec<double> qd_before = l.ctrl.status().qd_ref_rad_s;
  ASSERT_GT(qd_before.norm(), 0.3);
  ASSERT_EQ(l.ctrl.stop(), Refusal::kNone);
  EXPECT_EQ(l.ctrl.state(), State::kStopping);
  EXPECT_EQ(l.ctrl.stop(), Refusal::kWrongState);
  JointVec<double> prev = l.ctrl.status().q_ref_rad;
  const JointVec<double> dir = move_delta().normalized();
  int ticks = 0;
  double speed_prev = qd_before.norm();
  while (l.ctrl.state() == State::kStopping && ticks < 1000) {
    const auto& st = l.step();
    // Still on the path (the move is a straight line in joint space) and never backwards.
    const JointVec<double> step = st.q_ref_rad - prev;
    EXPECT_GE(step.dot(dir), -1e-9);
    EXPECT_LT((step - step.dot(dir) * dir).norm(), 1e-6);
    // Speed falls (within the 3-point/5-point rounding of the window).
    EXPECT_LE(st.qd_ref_rad_s.norm(), speed_prev + 0.02);
    speed_prev = st.qd_ref_rad_s.norm();
    prev = st.q_ref_rad;
    ++ticks;
  }
  EXPECT_EQ(l.ctrl.state(), State::kHolding);
  EXPECT_NEAR(ticks, static_cast<int>(l.ctrl.config().stop_ramp_ticks) + 3, 3);
  EXPECT_EQ(l.ctrl.queue().size(), 0u) << "the rest of the path is dropped";
  l.run(300);
  EXPECT_LT(l.plant.qd().norm(), 1e-3);
}

TEST(Controller, MethodSwitchWhileHoldingHasNoTorqueStep) {
  Loop l(Method::kPd);
  l.plant.reset(test_pose());
  l.step();
  ASSERT_EQ(l.ctrl.enable(), Refusal::kNone);
  l.run(2000);  // settled with the pd sag
  double max_step = 0.0;
  JointVec<double> prev = l.ctrl.status().torque.command;
  ASSERT_EQ(l.ctrl.set_method(Method::kGravity), Refusal::kNone);
  for (int i = 0; i < 5000; ++i) {
    const auto& st = l.step();
    max_step = std::max(max_step, (st.torque.command - prev).cwiseAbs().maxCoeff());
    prev = st.torque.command;
  }
  robot::RneaData<double> data;
  const double g_max = robot::gravity(l.model, data, test_pose()).cwiseAbs().maxCoeff();
  ASSERT_GT(g_max, 10.0);
  // A raw switch would step by G (tens of N·m); the blend spreads it over 200 ticks.
  EXPECT_LT(max_step, 0.05 * g_max);
  // And it ends holding within a count, as gravity compensation does.
  EXPECT_LT((l.plant.q() - test_pose()).cwiseAbs().maxCoeff(), 1e-5);
}

TEST(Controller, FaultLatchesAndClearsOnlyByCommandOnceTheCauseIsGone) {
  Loop l(Method::kGravity);
  l.plant.reset(test_pose());
  l.step();
  ASSERT_EQ(l.ctrl.enable(), Refusal::kNone);
  control::TickInput in;
  in.encoder_raw = l.plant.encoder_raw();
  in.encoder_read_ok = false;  // the encoder bus fails
  const auto& out = l.ctrl.tick(in, l.hal);
  EXPECT_EQ(l.ctrl.state(), State::kFault);
  EXPECT_FALSE(out.power_stage_on);
  EXPECT_NE(l.ctrl.status().faults & control::bits(control::Fault::kEncoderInvalid), 0u);
  for (double t : out.motor_torque_Nm)
    EXPECT_EQ(t, 0.0);
  EXPECT_EQ(l.ctrl.enable(), Refusal::kWrongState);
  EXPECT_EQ(l.ctrl.disable(), Refusal::kWrongState);
  l.ctrl.tick(in, l.hal);  // still failing
  EXPECT_EQ(l.ctrl.clear_fault(), Refusal::kCauseActive);
  l.step();  // reads work again
  EXPECT_EQ(l.ctrl.state(), State::kFault) << "a fault stays latched without a clear";
  EXPECT_EQ(l.ctrl.clear_fault(), Refusal::kNone);
  EXPECT_EQ(l.ctrl.state(), State::kDisabled);
  EXPECT_EQ(l.ctrl.enable(), Refusal::kNone);
}

TEST(Controller, FollowingErrorOnABlockedJointLatches) {
  Loop l(Method::kGravity);
  l.plant.reset(test_pose());
  l.step();
  ASSERT_EQ(l.ctrl.enable(), Refusal::kNone);
  Feeder f{quintic_move(test_pose(), move_delta(), 800)};
  f.fill(l.ctrl.queue());
  ASSERT_EQ(l.ctrl.start(), Refusal::kNone);
  const auto raw0 = l.plant.encoder_raw();
  int ticks = 0;
  while (l.ctrl.state() == State::kTracking && ticks < 800) {
    f.fill(l.ctrl.queue());
    control::TickInput in;
    in.tick = l.tick++;
    in.encoder_raw = l.plant.encoder_raw();
    in.encoder_raw[3] = raw0[3];  // joint 4 blocked where it started
    l.ctrl.tick(in, l.hal);
    l.plant.advance(JointVec<double>::Zero());
    l.plant.reset(l.plant.q(), JointVec<double>::Zero());
    ++ticks;
  }
  EXPECT_EQ(l.ctrl.state(), State::kFault);
  EXPECT_NE(l.ctrl.status().faults & control::bits(control::Fault::kFollowingError), 0u);
}

TEST(Controller, QueueUnderflowMidTrajectoryFaults) {
  Loop l(Method::kComplete);
  l.plant.reset(test_pose());
  l.step();
  ASSERT_EQ(l.ctrl.enable(), Refusal::kNone);
  auto pts = quintic_move(test_pose(), move_delta(), 300);
  pts.resize(100);  // the producer dies: no last point ever comes
  Feeder f{pts};
  f.fill(l.ctrl.queue());
  ASSERT_EQ(l.ctrl.start(), Refusal::kNone);
  l.run(110);
  EXPECT_EQ(l.ctrl.state(), State::kFault);
  EXPECT_NE(l.ctrl.status().faults & control::bits(control::Fault::kQueueUnderflow), 0u);
}

TEST(Controller, RefusesAQueuedPointOutsideTheLimits) {
  Loop l(Method::kComplete);
  l.plant.reset(test_pose());
  l.step();
  ASSERT_EQ(l.ctrl.enable(), Refusal::kNone);
  auto pts = quintic_move(test_pose(), move_delta(), 300);
  pts[150].q_q28(2) += static_cast<std::int32_t>(0.1 * traj::kQ28One);  // a 0.1 rad jump
  Feeder f{pts};
  f.fill(l.ctrl.queue());
  ASSERT_EQ(l.ctrl.start(), Refusal::kNone);
  double max_ref_step = 0.0;
  JointVec<double> prev = l.ctrl.status().q_ref_rad;
  for (int i = 0; i < 200; ++i) {
    f.fill(l.ctrl.queue());
    const auto& st = l.step();
    if (i > 0)
      max_ref_step = std::max(max_ref_step, (st.q_ref_rad - prev).cwiseAbs().maxCoeff());
    prev = st.q_ref_rad;
  }
  EXPECT_EQ(l.ctrl.state(), State::kFault);
  EXPECT_NE(l.ctrl.status().faults & control::bits(control::Fault::kReferenceInvalid), 0u);
  EXPECT_LT(max_ref_step, 0.01) << "the bad point never became a setpoint";
}

// Whatever arrives, the tick allocates nothing, throws nothing, and its torque is finite and
// inside the limits.
TEST(Controller, TickIsAllocationFreeFiniteAndBoundedForAnyInput) {
  std::mt19937 rng(12345);
  std::uniform_int_distribution<std::uint32_t> any;
  for (Method m : {Method::kPd, Method::kGravity, Method::kComplete}) {
    Loop l(m);
    l.plant.reset(test_pose());
    l.step();
    ASSERT_EQ(l.ctrl.enable(), Refusal::kNone);
    for (int i = 0; i < 20000; ++i) {
      control::TickInput in;
      in.tick = static_cast<std::uint32_t>(i);
      const int mode = i % 4;
      for (std::size_t j = 0; j < kNumJoints; ++j) {
        in.encoder_raw[j] = mode == 0   ? any(rng)
                            : mode == 1 ? (i % 8 < 4 ? 0x7FFFFFFFu : 0x80000000u)
                            : mode == 2 ? 0u
                                        : 0xFFFFFFFFu;
      }
      in.encoder_read_ok = (i % 97) != 0;
      Eigen::internal::set_is_malloc_allowed(false);
      const control::TickOutput<double>* out = nullptr;
      EXPECT_NO_THROW(out = &l.ctrl.tick(in, l.hal));
      Eigen::internal::set_is_malloc_allowed(true);
      for (std::size_t j = 0; j < kNumJoints; ++j) {
        const double t = out->motor_torque_Nm[j];
        ASSERT_TRUE(std::isfinite(t));
        ASSERT_LE(std::abs(t), l.desc.drives[j].motor_peak_torque_Nm * (1.0 + 1e-12));
      }
      if (l.ctrl.state() == State::kFault) {
        l.ctrl.clear_fault();
        l.ctrl.enable();
      }
    }
  }
}

// The gain bounds (control::gain_bounds, docs/architecture.md "Gain bounds"), every edge on
// every joint, disabled and holding: Kp and Kd at their maxima accepted, just above refused
// (kGainAboveBound), and so is a Kp above Kd / T; with torque on (holding) Kp at its minimum
// accepted, just below and zero refused (kGainBelowMinimum), while disabled accepted but then
// enable refused; every refusal keeps the gains in force.
TEST(Controller, GainsBeyondTheirBoundsAreRefusedWithTheirCode) {
  Loop l(Method::kGravity);
  l.plant.reset(test_pose());
  l.step();
  ASSERT_EQ(l.ctrl.state(), State::kDisabled);
  const control::GainBounds<double>& b = l.ctrl.config().gain_bounds;
  const control::Gains<double> placed = l.ctrl.config().gains;
  EXPECT_EQ(b.kd_per_kp_min_s, kTick_s);
  for (Eigen::Index j = 0; j < 6; ++j) {
    EXPECT_GT(b.kp_max_Nm_per_rad(j), placed.kp_Nm_per_rad(j)) << "J" << j + 1;
    EXPECT_GT(b.kd_max_Nms_per_rad(j), placed.kd_Nms_per_rad(j)) << "J" << j + 1;
    EXPECT_LT(b.kp_min_Nm_per_rad(j), placed.kp_Nm_per_rad(j)) << "J" << j + 1;
    EXPECT_GT(b.kp_min_Nm_per_rad(j), 0.0) << "J" << j + 1;
    EXPECT_GE(b.kd_max_Nms_per_rad(j), b.kp_max_Nm_per_rad(j) * kTick_s) << "J" << j + 1;
  }
  auto with = [&](Eigen::Index j, double kp, double kd) {
    control::Gains<double> g = placed;
    g.kp_Nm_per_rad(j) = kp;
    g.kd_Nms_per_rad(j) = kd;
    return g;
  };
  auto expect_in_force = [&](const control::Gains<double>& g) {
    EXPECT_EQ(l.ctrl.config().gains.kp_Nm_per_rad, g.kp_Nm_per_rad);
    EXPECT_EQ(l.ctrl.config().gains.kd_Nms_per_rad, g.kd_Nms_per_rad);
  };
  constexpr double kUp = 1e300, kInf = std::numeric_limits<double>::infinity();
  for (State s : {State::kDisabled, State::kHolding}) {
    if (s == State::kHolding) {
      ASSERT_EQ(l.ctrl.enable(), Refusal::kNone);
    }
    ASSERT_EQ(l.ctrl.state(), s);
    for (Eigen::Index j = 0; j < 6; ++j) {
      const double kp_max = b.kp_max_Nm_per_rad(j), kd_max = b.kd_max_Nms_per_rad(j);
      const double kp_min = b.kp_min_Nm_per_rad(j);
      const double kp = placed.kp_Nm_per_rad(j), kd = placed.kd_Nms_per_rad(j);
      for (const control::Gains<double>& g :
           {with(j, std::nextafter(kp_max, kUp), kd_max), with(j, kp, std::nextafter(kd_max, kUp)),
            with(j, 1e7, kd), with(j, kp, 1e6), with(j, kInf, kd), with(j, kp, kInf),
            // Kp above Kd / T: too little damping for the sampled loop (Kd = 0 among them).
            with(j, kp, kp * kTick_s * (1.0 - 1e-9)), with(j, kp, 0.0)}) {
        EXPECT_EQ(l.ctrl.set_gains(g), Refusal::kGainAboveBound) << "J" << j + 1;
        EXPECT_EQ(l.ctrl.status().last_refusal, Refusal::kGainAboveBound);
        expect_in_force(placed);
      }
      ASSERT_EQ(l.ctrl.set_gains(with(j, kp_max, kd_max)), Refusal::kNone) << "J" << j + 1;
      ASSERT_EQ(l.ctrl.set_gains(with(j, kp, kd_max)), Refusal::kNone);
      ASSERT_EQ(l.ctrl.set_gains(with(j, kp, kp * kTick_s * (1.0 + 1e-9))), Refusal::kNone);
      ASSERT_EQ(l.ctrl.set_gains(with(j, kp_min, kd)), Refusal::kNone);
      const Refusal low = s == State::kHolding ? Refusal::kGainBelowMinimum : Refusal::kNone;
      ASSERT_EQ(l.ctrl.set_gains(placed), Refusal::kNone);
      EXPECT_EQ(l.ctrl.set_gains(with(j, std::nextafter(kp_min, 0.0), kd)), low) << "J" << j + 1;
      if (s == State::kHolding) {
        expect_in_force(placed);
      }
      ASSERT_EQ(l.ctrl.set_gains(placed), Refusal::kNone);
      EXPECT_EQ(l.ctrl.set_gains(with(j, 0.0, kd)), low) << "J" << j + 1;
      if (s == State::kDisabled) {
        // Disabled, Kp = 0 is taken; torque on with it is not.
        EXPECT_EQ(l.ctrl.enable(), Refusal::kGainBelowMinimum);
        EXPECT_EQ(l.ctrl.state(), State::kDisabled);
      }
      ASSERT_EQ(l.ctrl.set_gains(placed), Refusal::kNone);
    }
  }
  // Kp = Kd = 0 while holding (accepted before the bounds): refused, the arm still held.
  EXPECT_EQ(l.ctrl.set_gains(control::Gains<double>{}), Refusal::kGainBelowMinimum);
  expect_in_force(placed);
  l.run(20);
  EXPECT_EQ(l.ctrl.state(), State::kHolding);
}

// Gains a configuration brings beyond the bounds never get torque (enable refuses them), and a
// configuration not built from the description (no bounds) accepts no gains at all.
TEST(Controller, EnableRefusesConfiguredGainsBeyondTheBounds) {
  const robot::Description& desc = robot::nominal();
  auto cfg = control::make_config<double>(desc, control::place_gains<double>(desc, test_pose()),
                                          Method::kGravity);
  cfg.gains.kd_Nms_per_rad(1) = 2.0 * cfg.gain_bounds.kd_max_Nms_per_rad(1);
  control::Controller<double> ctrl(cfg, robot::make_rnea_model<double>(desc));
  sim::RigidPlant plant{desc};
  plant.reset(test_pose());
  hal::InProcessHal hal;
  control::TickInput in;
  in.encoder_raw = plant.encoder_raw();
  ctrl.tick(in, hal);
  ASSERT_EQ(ctrl.state(), State::kDisabled);
  EXPECT_EQ(ctrl.enable(), Refusal::kGainAboveBound);
  EXPECT_EQ(ctrl.state(), State::kDisabled);

  control::ControllerConfig<double> bare = cfg;
  bare.gain_bounds = control::GainBounds<double>{};
  control::Controller<double> unbounded(bare, robot::make_rnea_model<double>(desc));
  unbounded.tick(in, hal);
  EXPECT_EQ(unbounded.set_gains(control::place_gains<double>(desc, test_pose())),
            Refusal::kGainAboveBound);
}
