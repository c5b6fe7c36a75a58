#pragma once
// The controller and its queue feeder, built and owned in one place (no bus): the half of the
// firmware's composition root (node/firmware.hpp) that in-process runs and replays use alone.
// The controller owns its dynamics model by value (inside its feedforward): nobody outside has
// to keep a model alive. Not copyable or movable (the CAN node refers to both members).
// Core headers only: no HAL.

#include <array>
#include <cstdint>

#include "ffdrive/control/config.hpp"
#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/node/feeder.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"

namespace ffdrive::node {

// What the controller's configuration is made from at boot, beside the robot description.
struct ControllerSetup {
  control::Method method = control::Method::kComplete;
  // The PD gains are placed at this pose (control::place_gains: 8 Hz, ζ 0.9).
  JointVec<double> gain_pose_rad = JointVec<double>::Zero();
  std::array<std::int64_t, kNumJoints> encoder_zero_counts{};
  // Ticks without fresh feedback before kWatchdog latches (0: ControllerConfig's default).
  std::uint32_t watchdog_ticks = 0;
};

// The controller's configuration from the description (control::make_config) with the gains
// placed in double at setup.gain_pose_rad and converted to S once.
template <typename S>
control::ControllerConfig<S> make_controller_config(const robot::Description& desc,
                                                    const ControllerSetup& setup) {
  const control::Gains<double> gd = control::place_gains<double>(desc, setup.gain_pose_rad);
  control::Gains<S> g;
  g.kp_Nm_per_rad = gd.kp_Nm_per_rad.template cast<S>();
  g.kd_Nms_per_rad = gd.kd_Nms_per_rad.template cast<S>();
  control::ControllerConfig<S> c = control::make_config<S>(desc, g, setup.method);
  for (std::size_t j = 0; j < kNumJoints; ++j)
    c.zero_counts[j] = setup.encoder_zero_counts[j];
  if (setup.watchdog_ticks != 0u)
    c.watchdog_ticks = setup.watchdog_ticks;
  return c;
}

template <typename S>
class ControlCore {
 public:
  using Model = robot::RneaModel<S>;

  // Without load data: the controller runs on `model` as it is (a payload lumped in, or none).
  ControlCore(const control::ControllerConfig<S>& config, const Model& model)
      : ctrl_(config, model) {}
  // With load data: `model` for links 1..5, link 6 rebuilt from arm_link6 (the arm's own link 6
  // without payload, robot::link_parameters(arm, 5)) plus the payload told by set_payload().
  ControlCore(const control::ControllerConfig<S>& config, const Model& model,
              const robot::InertialParams& arm_link6)
      : ctrl_(config, model, arm_link6) {}
  // The arm parameters `arm` (no payload) of `desc`, with load data, the configuration from
  // `setup`: what a drive builds at boot.
  ControlCore(const robot::Description& desc, const robot::StdParams& arm,
              const ControllerSetup& setup)
      : ctrl_(make_controller_config<S>(desc, setup), robot::make_rnea_model<S>(desc, arm),
              robot::link_parameters(arm, kNumJoints - 1)) {}
  ControlCore(const ControlCore&) = delete;
  ControlCore& operator=(const ControlCore&) = delete;

  control::Controller<S>& controller() { return ctrl_; }
  const control::Controller<S>& controller() const { return ctrl_; }
  const Model& model() const { return ctrl_.model(); }
  QueueFeeder& feeder() { return feeder_; }
  const QueueFeeder& feeder() const { return feeder_; }

 private:
  control::Controller<S> ctrl_;
  QueueFeeder feeder_;
};

}  // namespace ffdrive::node
