// The fixed-point controller on the gate path against the Simbody plant (elastic joints,
// friction, current-loop lag, torque limits), in lockstep, beside the float controller the M4F
// image runs: the same Controller<S> template, complete compensation. The fixed-point (M3,
// Q15.16) variant's maximum joint tracking error must be within 2 % of the float variant's, on
// every joint.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <vector>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/fixed/fixed.hpp"
#include "ffdrive/hal/inproc.hpp"
#include "ffdrive/sim/planner.hpp"
#include "ffdrive/sim/plant.hpp"
#include "ffdrive/sim/teach_points.hpp"
#include "ffdrive/variant.hpp"

using namespace ffdrive;
using Fixed = M3Scalar;

namespace {

struct Tracking {
  bool completed = false;
  JointVec<double> max_error_rad = JointVec<double>::Zero();  // |q* − q_link| while tracking
  std::uint32_t saturated_ticks = 0;
  std::uint32_t fixed_saturations = 0;
};

template <typename S>
Tracking run(const std::vector<JointVec<double>>& q_points) {
  const auto& desc = robot::nominal();
  const auto model = robot::make_rnea_model<S>(desc);
  const auto gd = control::place_gains<double>(desc, q_points.front());
  control::Gains<S> gains;
  gains.kp_Nm_per_rad = gd.kp_Nm_per_rad.template cast<S>();
  gains.kd_Nms_per_rad = gd.kd_Nms_per_rad.template cast<S>();
  sim::PlantConfig pc;
  auto cfg = control::make_config<S>(desc, gains, control::Method::kComplete);
  for (std::size_t j = 0; j < kNumJoints; ++j)
    cfg.zero_counts[j] = pc.encoder_zero_counts[j];
  control::Controller<S> ctrl(cfg, model);
  sim::Plant plant(pc, desc);
  plant.reset(q_points.front());
  hal::InProcessHal hal;
  fixed::reset_saturation_counters();
  Tracking res;
  std::uint32_t tick = 0;
  auto step = [&] {
    const sim::PlantSensors& s = plant.sensors();
    control::TickInput in;
    in.tick = tick++;
    in.encoder_raw = s.encoder_raw;
    hal.cycles += 1000;
    const auto& out = ctrl.tick(in, hal);
    JointVec<double> motor;
    for (std::size_t j = 0; j < kNumJoints; ++j)
      motor(static_cast<Eigen::Index>(j)) = static_cast<double>(out.motor_torque_Nm[j]);
    plant.set_motor_torque_command(motor);
    if (ctrl.state() == control::State::kTracking) {
      for (Eigen::Index j = 0; j < 6; ++j) {
        const double e =
            std::abs(static_cast<double>(ctrl.status().q_ref_rad(j)) - s.q_link_true_rad(j));
        res.max_error_rad(j) = std::max(res.max_error_rad(j), e);
      }
    }
    plant.advance_1ms();
  };
  step();
  EXPECT_EQ(ctrl.enable(), control::Refusal::kNone);
  for (int i = 0; i < 300; ++i)
    step();
  std::size_t next = 0;
  auto feed = [&] {
    while (next < q_points.size()) {
      traj::QueuedPoint p;
      EXPECT_EQ(traj::rad_to_q28(q_points[next], p.q_q28), traj::AngleStatus::kOk);
      p.last = next + 1 == q_points.size();
      if (ctrl.queue().push(p) != traj::RingStatus::kOk)
        break;
      ++next;
    }
  };
  feed();
  EXPECT_EQ(ctrl.start(), control::Refusal::kNone);
  while (ctrl.state() == control::State::kTracking) {
    step();
    feed();
  }
  res.completed = ctrl.state() == control::State::kHolding;
  res.saturated_ticks = ctrl.status().saturated_ticks;
  res.fixed_saturations = fixed::saturation_counters().total();
  return res;
}

}  // namespace

TEST(FixedTracking, GatePathMaxErrorWithinTwoPercentOfFloat) {
  sim::TeachPoints points;
  const sim::TeachError te = sim::load_teach_points(sim::default_gate_points_file(), points);
  ASSERT_EQ(te.code, sim::TeachErrorCode::kOk) << te.message;
  std::vector<JointVec<double>> q;
  const sim::PlanResult plan = sim::plan_path(points, sim::default_gate_path(), {}, q);
  ASSERT_TRUE(plan.ok()) << plan.message;

  const Tracking fl = run<float>(q);
  const Tracking fx = run<Fixed>(q);
  ASSERT_TRUE(fl.completed);
  ASSERT_TRUE(fx.completed);
  std::printf("gate path, complete method, %zu points; max |q* - q_link| [mrad]:\n", q.size());
  std::printf("  float: ");
  for (Eigen::Index j = 0; j < 6; ++j)
    std::printf("%.3f ", 1e3 * fl.max_error_rad(j));
  std::printf("\n  fixed: ");
  for (Eigen::Index j = 0; j < 6; ++j)
    std::printf("%.3f ", 1e3 * fx.max_error_rad(j));
  std::printf("\n  torque-saturated ticks float %u fixed %u; fixed-point saturations %u\n",
              fl.saturated_ticks, fx.saturated_ticks, fx.fixed_saturations);
  for (Eigen::Index j = 0; j < 6; ++j)
    EXPECT_LE(std::abs(fx.max_error_rad(j) - fl.max_error_rad(j)), 0.02 * fl.max_error_rad(j))
        << "joint " << j;
  EXPECT_EQ(fx.fixed_saturations, 0u);
}
