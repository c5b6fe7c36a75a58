#pragma once
// The composition root of the firmware: one object that owns the controller (with its dynamics
// model by value, inside the feedforward), the queue feeder and the CAN node, wired together,
// so nothing outside has to keep a model or a controller alive for a reference member. The
// host programs, the in-memory bus runs, the tests and the node image build their firmware
// through it; runs without a bus (in-process, replays) use its half ControlCore
// (node/control_core.hpp).
//
// Not copyable or movable: the node refers to the controller and the feeder beside it. On the
// MCU it is a static object (or placement-new'd into static storage) built before the tick
// starts; building one runs the double-precision setup (gain placement), never in a tick.

#include "ffdrive/hal/hal.hpp"
#include "ffdrive/node/control_core.hpp"
#include "ffdrive/node/node.hpp"

namespace ffdrive::node {

template <typename S>
class Firmware {
 public:
  using Model = robot::RneaModel<S>;

  Firmware(hal::CanPort& port, const control::ControllerConfig<S>& config, const Model& model,
           const NodeConfig& node_config)
      : core_(config, model), node_(port, core_.controller(), node_config, &core_.feeder()) {}
  Firmware(hal::CanPort& port, const control::ControllerConfig<S>& config, const Model& model,
           const robot::InertialParams& arm_link6, const NodeConfig& node_config)
      : core_(config, model, arm_link6),
        node_(port, core_.controller(), node_config, &core_.feeder()) {}
  Firmware(hal::CanPort& port, const robot::Description& desc, const robot::StdParams& arm,
           const ControllerSetup& setup, const NodeConfig& node_config)
      : core_(desc, arm, setup), node_(port, core_.controller(), node_config, &core_.feeder()) {}
  Firmware(const Firmware&) = delete;
  Firmware& operator=(const Firmware&) = delete;

  control::Controller<S>& controller() { return core_.controller(); }
  const control::Controller<S>& controller() const { return core_.controller(); }
  QueueFeeder& feeder() { return core_.feeder(); }
  const QueueFeeder& feeder() const { return core_.feeder(); }
  Node<S>& node() { return node_; }
  const Node<S>& node() const { return node_; }

 private:
  ControlCore<S> core_;
  Node<S> node_;
};

}  // namespace ffdrive::node
