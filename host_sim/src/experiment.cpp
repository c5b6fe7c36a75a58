// The in-process lockstep run of the experiment: controller tick, torque to the plant, 1 ms of
// plant, next tick. Deterministic: no clock, no threads, seeded plant.
#include "ffdrive/sim/experiment.hpp"

#include <memory>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/hal/inproc.hpp"
#include "ffdrive/node/control_core.hpp"
#include "ffdrive/sim/progress.hpp"

namespace ffdrive::sim {

namespace {

template <typename S>
JointVec<double> to_double(const JointVec<S>& v) {
  return v.template cast<double>();
}

template <typename S>
control::ControllerStatus<double> status_to_double(const control::ControllerStatus<S>& s) {
  control::ControllerStatus<double> d;
  d.tick = s.tick;
  d.state = s.state;
  d.method = s.method;
  d.faults = s.faults;
  d.fault_history = s.fault_history;
  d.last_refusal = s.last_refusal;
  d.refused_commands = s.refused_commands;
  d.q_ref_rad = to_double(s.q_ref_rad);
  d.qd_ref_rad_s = to_double(s.qd_ref_rad_s);
  d.qdd_ref_rad_s2 = to_double(s.qdd_ref_rad_s2);
  d.q_rad = to_double(s.q_rad);
  d.qd_rad_s = to_double(s.qd_rad_s);
  d.error_rad = to_double(s.error_rad);
  d.torque.pd = to_double(s.torque.pd);
  d.torque.feedforward = to_double(s.torque.feedforward);
  d.torque.command = to_double(s.torque.command);
  d.saturated_mask = s.saturated_mask;
  d.saturated_ticks = s.saturated_ticks;
  d.reference_index = s.reference_index;
  d.payload_changes = s.payload_changes;
  d.timers = s.timers;
  return d;
}

template <typename S>
ExperimentResult run(const std::vector<JointVec<double>>& q_points, const ExperimentConfig& cfg) {
  ExperimentResult res;
  if (q_points.size() < 2) {
    res.message = "the joint queue needs at least two points";
    return res;
  }
  const robot::Description& desc = cfg.controller_description;
  // Load data unless a whole model with its payload lumped in is given.
  const bool load_data = !cfg.use_model_params;
  const robot::StdParams arm = cfg.use_arm_params ? cfg.arm_params : robot::arm_parameters(desc);
  const robot::RneaModel<S> model = load_data ? robot::make_rnea_model<S>(desc, arm)
                                              : robot::make_rnea_model<S>(desc, cfg.model_params);
  const control::Gains<double> gains_d = control::place_gains<double>(desc, q_points.front());
  control::Gains<S> gains;
  gains.kp_Nm_per_rad = gains_d.kp_Nm_per_rad.cast<S>();
  gains.kd_Nms_per_rad = gains_d.kd_Nms_per_rad.cast<S>();
  res.gains = gains_d;
  control::ControllerConfig<S> ccfg = control::make_config<S>(desc, gains, cfg.method);
  for (std::size_t j = 0; j < kNumJoints; ++j)
    ccfg.zero_counts[j] = cfg.plant.encoder_zero_counts[j];
  // Built through the firmware's composition root (the controller owns its model).
  const std::unique_ptr<node::ControlCore<S>> core =
      load_data ? std::make_unique<node::ControlCore<S>>(
                      ccfg, model, robot::link_parameters(arm, kNumJoints - 1))
                : std::make_unique<node::ControlCore<S>>(ccfg, model);
  control::Controller<S>& ctrl = core->controller();
  if (load_data) {
    // Told at boot; it takes effect at the first tick.
    const control::Refusal pr = ctrl.set_payload(cfg.controller_payload);
    if (pr != control::Refusal::kNone) {
      res.message = std::string("controller payload refused: ") + control::to_string(pr);
      return res;
    }
  }

  Plant plant(cfg.plant, desc);
  plant.reset(q_points.front());
  hal::InProcessHal hal;

  // Each tick: the plant's encoders in, the controller, the torque out, 1 ms of plant; the log
  // takes the feedforward's four terms apart from the controller after its tick.
  const auto terms_ws = std::make_unique<robot::RneaData<S>>();
  std::uint32_t tick = 0;
  bool powered = false;
  auto step = [&]() {
    const PlantSensors& s = plant.sensors();
    control::TickInput in;
    in.tick = tick++;
    in.encoder_raw = s.encoder_raw;
    hal.cycles += 1000;  // lockstep: the stage timers count a fixed budget, not wall time
    const auto& out = ctrl.tick(in, hal);
    JointVec<double> motor;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      motor(static_cast<Eigen::Index>(j)) = static_cast<double>(out.motor_torque_Nm[j]);
    }
    // Until the first enable the brakes hold the arm (the plant keeps its reset holding
    // torque); from then on the drives apply the command while their power stage is on.
    if (out.power_stage_on) {
      plant.set_motor_torque_command(motor);
      powered = true;
    } else if (powered) {
      plant.set_motor_torque_command(JointVec<double>::Zero());
    }
    const auto& st = ctrl.status();
    LogRow row;
    record_plant(s, row);
    // Saturated: the current loop hit its peak, or the controller clamped the command to it
    // (a command exactly at the limit may not exceed the plant's peak after rounding).
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      row.saturated[j] = row.saturated[j] || ((st.saturated_mask >> j) & 1u) != 0u;
    }
    row.state = static_cast<std::uint8_t>(st.state);
    row.fault_code = static_cast<std::uint16_t>(st.faults & 0xFFFFu);
    row.q_ref_rad = to_double(st.q_ref_rad);
    row.qd_ref_rad_s = to_double(st.qd_ref_rad_s);
    row.qdd_ref_rad_s2 = to_double(st.qdd_ref_rad_s2);
    row.q_meas_rad = to_double(st.q_rad);
    row.tau_pd_Nm = to_double(st.torque.pd);
    const control::FeedforwardTerms<S> ff = ctrl.feedforward_terms(*terms_ws);
    row.tau_gravity_Nm = to_double(ff.gravity);
    row.tau_inertial_Nm = to_double(ff.inertial);
    row.tau_coriolis_Nm = to_double(ff.coriolis);
    row.tau_friction_Nm = to_double(ff.friction);
    row.tau_command_Nm = to_double(st.torque.command);
    res.log.push_back(row);
    plant.advance_1ms();
  };

  const auto settle_ticks = static_cast<int>(cfg.settle_s / kTick_s + 0.5);
  const auto after_ticks = static_cast<int>(cfg.after_stop_s / kTick_s + 0.5);
  res.log.reserve(q_points.size() + static_cast<std::size_t>(settle_ticks + after_ticks) + 8);
  // One row per tick: boot, rest, the points (+2 to reach the hold), the hold after the stop.
  Progress progress(control::to_string(cfg.method),
                    q_points.size() + static_cast<std::size_t>(settle_ticks + after_ticks) + 3,
                    cfg.progress);

  step();  // boot -> disabled on the first valid encoder read
  if (ctrl.enable() != control::Refusal::kNone) {
    res.message = "enable refused";
    return res;
  }
  for (int i = 0; i < settle_ticks; ++i) {
    step();
    progress.update(res.log.size());
  }

  // The producer: the points into the queue as it frees up (full: next tick).
  node::QueueFeeder& feeder = core->feeder();
  feeder.set_points(q_points.data(), q_points.size());
  feeder.begin();
  auto feed = [&]() { return feeder.feed(ctrl.queue()); };
  if (!feed()) {
    res.message = "a joint point is outside the Q3.28 range";
    return res;
  }
  const control::Refusal r = ctrl.start();
  if (r != control::Refusal::kNone) {
    res.message = std::string("start refused: ") + control::to_string(r);
    return res;
  }
  while (ctrl.state() == control::State::kTracking) {
    step();
    feed();
    progress.update(res.log.size());
  }
  res.completed = ctrl.state() == control::State::kHolding;
  if (!res.completed) {
    res.message = std::string("trajectory ended in state ") + control::to_string(ctrl.state());
  }
  for (int i = 0; i < after_ticks; ++i) {
    step();
    progress.update(res.log.size());
  }
  progress.finish(res.log.size());
  res.final_status = status_to_double(ctrl.status());
  return res;
}

}  // namespace

robot::Payload payload_from_mass(double mass_kg, const robot::Description& d) {
  return robot::scaled_payload(d, mass_kg);
}

ExperimentResult run_experiment(const std::vector<JointVec<double>>& q_points,
                                const ExperimentConfig& config) {
  switch (config.scalar) {
    case Scalar::kDouble:
      return run<double>(q_points, config);
    case Scalar::kFloat:
      return run<float>(q_points, config);
  }
  return {};
}

}  // namespace ffdrive::sim
