// The controller's tracking claim on the paper's gate path with a perfect model
// (docs/architecture.md, "Two deliberate departures"): the rigid plant is the controller's own
// model, so complete compensation should leave almost nothing to the PD.
#include <gtest/gtest.h>

#include <cstdio>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/hal/inproc.hpp"
#include "ffdrive/sim/planner.hpp"
#include "ffdrive/sim/rigid_plant.hpp"
#include "ffdrive/sim/teach_points.hpp"

using namespace ffdrive;

namespace {

struct GateRun {
  double max_error_rad = 0.0;
  std::uint32_t saturated_ticks = 0;
  bool completed = false;
};

GateRun run_gate(control::Method method, const std::vector<JointVec<double>>& q) {
  const robot::Description& desc = robot::nominal();
  const auto model = robot::make_rnea_model<double>(desc);
  control::Controller<double> ctrl(
      control::make_config<double>(desc, control::place_gains<double>(desc, q.front()), method),
      model);
  sim::RigidPlant plant(desc, 4);
  plant.reset(q.front());
  hal::InProcessHal hal;
  std::uint32_t tick = 0;
  auto step = [&] {
    control::TickInput in;
    in.tick = tick++;
    in.encoder_raw = plant.encoder_raw();
    const auto& out = ctrl.tick(in, hal);
    JointVec<double> tau;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      tau(static_cast<Eigen::Index>(j)) = out.motor_torque_Nm[j] * desc.drives[j].gear_ratio;
    }
    plant.advance(tau);
  };
  step();  // boot: the first tick reads the encoders with the torque still off
  EXPECT_EQ(ctrl.enable(), control::Refusal::kNone);
  for (int i = 0; i < 300; ++i)
    step();  // settle the 1 ms of free fall before the enable
  std::size_t next = 0;
  auto feed = [&] {
    while (next < q.size()) {
      traj::QueuedPoint p;
      EXPECT_EQ(traj::rad_to_q28(q[next], p.q_q28), traj::AngleStatus::kOk);
      p.last = next + 1 == q.size();
      if (ctrl.queue().push(p) != traj::RingStatus::kOk)
        break;
      ++next;
    }
  };
  feed();
  EXPECT_EQ(ctrl.start(), control::Refusal::kNone);
  GateRun r;
  while (ctrl.state() == control::State::kTracking) {
    step();
    feed();
    r.max_error_rad = std::max(r.max_error_rad, ctrl.status().error_rad.cwiseAbs().maxCoeff());
  }
  r.completed = ctrl.state() == control::State::kHolding;
  r.saturated_ticks = ctrl.status().saturated_ticks;
  return r;
}

std::vector<JointVec<double>> plan_gate(double speed_scale) {
  sim::TeachPoints pts;
  EXPECT_TRUE(sim::load_teach_points(sim::default_gate_points_file(), pts).ok());
  sim::PlanOptions opt;
  opt.v_max_m_s *= speed_scale;
  opt.a_max_m_s2 *= speed_scale * speed_scale;
  opt.jerk_ratio_per_s *= speed_scale;
  std::vector<JointVec<double>> q;
  const sim::PlanResult r = sim::plan_path(pts, sim::default_gate_path(), opt, q);
  EXPECT_TRUE(r.ok()) << r.message;
  return q;
}

}  // namespace

TEST(ControllerGate, CompleteTracksAPerfectModelTenTimesBetterThanPd) {
  // The full-speed gate saturates the drives near p7/p8 (the paper says the torque is "obviously
  // not enough" there). Torque limits would hide the comparison of the control laws, so this test
  // uses the largest time-scaled copy of the path that never saturates.
  double scale = 1.0;
  std::vector<JointVec<double>> q;
  GateRun complete;
  for (; scale > 0.1; scale *= 0.8) {
    q = plan_gate(scale);
    complete = run_gate(control::Method::kComplete, q);
    if (complete.saturated_ticks == 0)
      break;
  }
  ASSERT_EQ(complete.saturated_ticks, 0u);
  const GateRun pd = run_gate(control::Method::kPd, q);
  std::printf("gate at speed scale %.3f (%zu ticks): complete max |e| %.3g rad, pd %.3g rad\n",
              scale, q.size(), complete.max_error_rad, pd.max_error_rad);
  EXPECT_TRUE(complete.completed);
  EXPECT_LE(complete.max_error_rad, 1e-4);
  EXPECT_GE(pd.max_error_rad, 10.0 * complete.max_error_rad);
}
