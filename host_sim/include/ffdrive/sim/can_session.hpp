#pragma once
// The firmware node on the host (docs/protocol.md): a thin wrapper around the core's CAN node
// (firmware/include/ffdrive/node/, built through node::Firmware, the same code an MCU image
// links) that adds what only the host has: the scripted experiment, a row and a trace record
// per tick, the run's length, the event log as text lines. Works on any hal::CanPort; the
// caller decides when a tick happens (lockstep: when the feedback has come; real time: on a
// timer):
//
//   session.begin_tick();            // SYNC k (plus status / heartbeat when due)
//   ... session.drain() until session.feedback_ready() or the tick's deadline ...
//   session.finish_tick();           // controller tick on the feedback, RPDO k
//
// Everything on the bus — feedback acceptance, watchdog input, the controlword policy, client
// commands, status, heartbeat, NMT, EMCY, the bus state — is node::Node's (node/node.hpp).
//
// The optional script runs the experiment as ffdrive-sim does (sim/experiment.cpp): enable
// after the first valid read, hold settle_s, queue the points and start, hold after_stop_s.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "ffdrive/can/codec.hpp"
#include "ffdrive/control/controller.hpp"
#include "ffdrive/hal/hal.hpp"
#include "ffdrive/node/firmware.hpp"
#include "ffdrive/node/node.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "ffdrive/sim/can_nodes.hpp"
#include "ffdrive/sim/event_log.hpp"
#include "ffdrive/sim/experiment.hpp"
#include "ffdrive/sim/log.hpp"
#include "ffdrive/sim/plant.hpp"

namespace ffdrive::sim {

struct SessionConfig {
  control::Method method = control::Method::kComplete;
  bool scripted = true;         // false: only commands from the bus move the state machine
  bool auto_enable = true;      // not scripted: enable once after the first valid read
  double settle_s = 0.3;        // script: hold at the first point before the start
  double after_stop_s = 2.5;    // script: hold after the last point
  std::uint32_t max_ticks = 0;  // the run's length in ticks (0: until the script is done)
  // Ticks without fresh feedback before the controller latches kWatchdog (0: the controller's
  // default, ControllerConfig::watchdog_ticks).
  std::uint32_t feedback_timeout_ticks = 0;
  std::uint32_t status_period_ticks = 10;      // firmware status TPDO (100 Hz)
  std::uint32_t heartbeat_period_ticks = 100;  // heartbeat (10 Hz)
  std::array<std::int64_t, kNumJoints> encoder_zero_counts{};
  bool record_rows = true;
  // The drive maps its torque-actual TPDO2 (0x281, identification runs): a lockstep caller
  // waits for it too (inputs_ready()), and each row records it as motor_torque_actual_Nm.
  bool expect_torque_actual = false;
  // The controller's payload (load data), told at boot; a client changes it with the set
  // payload command (0x610 code 0x08). The plant's true payload is the drive's own.
  robot::Payload payload = robot::payload_of(robot::nominal());
  // The controller's arm parameters (no payload, e.g. params::ParamSet::arm_params());
  // otherwise the description's arm.
  bool use_arm_params = false;
  robot::StdParams arm_params = robot::StdParams::Zero();
};

// What the tick decided about the feedback and the drive, one record per tick: the hil checks
// judge every reaction to a feedback gap from it (docs/hil.md), whatever the scheduler did.
struct TickTrace {
  bool feedback_fresh = false;    // the feedback of this tick's SYNC was there
  std::uint32_t stale_ticks = 0;  // the controller's count of ticks without fresh feedback
  std::uint8_t state = 0;         // control::State after the tick
  std::uint32_t faults = 0;       // latched fault bits after the tick
  std::uint16_t controlword = 0;  // sent to the drive with this tick's command
};

// The node's counters (node::NodeStats): the host reports them as they are.
using SessionStats = node::NodeStats;

template <typename S>
class FirmwareSession {
 public:
  FirmwareSession(hal::CanPort& port, const robot::Description& desc,
                  std::vector<JointVec<double>> q_points, const SessionConfig& cfg,
                  const JointVec<double>& gain_pose)
      : cfg_(cfg),
        q_points_(std::move(q_points)),
        fw_(port, desc, arm_params_of(desc, cfg), controller_setup(cfg, gain_pose),
            node_config(cfg)) {
    fw_.feeder().set_points(q_points_.data(), q_points_.size());
    // The load data at boot: a payload the controller refuses ends the run before it starts.
    const control::Refusal r = fw_.controller().set_payload(cfg.payload);
    if (r != control::Refusal::kNone) {
      failure_ = std::string("the controller refused its payload: ") + control::to_string(r);
      done_ = true;
      phase_ = Phase::kDone;
    }
    fw_.node().boot();
  }
  FirmwareSession(const FirmwareSession&) = delete;
  FirmwareSession& operator=(const FirmwareSession&) = delete;

  // Where the node's events go, one line each (EventLines): each fault as it latches (name,
  // stop category), the hold ending in torque off, the quick stop handed to the drive and
  // back, faults cleared, the CAN bus state. nullptr: no log.
  void set_log(hal::Log* log) {
    lines_.set_log(log);
    fw_.node().set_event_sink(log != nullptr ? &lines_ : nullptr);
  }

  // ---- The tick, in three calls ----

  void begin_tick() { fw_.node().begin_tick(tick_); }

  // Reads every frame pending on the port, past error frames, and reports each change of the
  // bus state. Returns the protocol frames handled.
  int drain() { return fw_.node().drain(); }

  hal::CanBusState bus_state() const { return fw_.node().bus_state(); }

  bool feedback_ready() const { return fw_.node().feedback_ready(); }
  // Everything a lockstep tick waits for: the feedback, and the torque actual when expected.
  bool inputs_ready() const { return fw_.node().inputs_ready(); }

  template <typename CycleCounter>
  void finish_tick(CycleCounter& clock) {
    fw_.node().finish_tick(clock);
    if (cfg_.record_rows) {
      record_row();
      const auto& st = controller().status();
      trace_.push_back(TickTrace{fw_.node().feedback_ready(), st.stale_ticks,
                                 static_cast<std::uint8_t>(st.state), st.faults,
                                 fw_.node().last_controlword()});
    }
    ++tick_;
    run_script();
    if (cfg_.max_ticks != 0u && tick_ >= cfg_.max_ticks)
      done_ = true;
  }

  // Tells every node the run is over (NMT stop): the plant program ends on it. False when the
  // port did not take the frame (link down, interface gone, queue full: see stop_until_sent).
  bool send_stop() { return fw_.node().send_stop(); }

  // One received frame, as drain() hands each to the node.
  void handle(const can::Frame& f) { fw_.node().handle(f); }

  void add_deadline_misses(std::uint32_t n) { fw_.node().add_deadline_misses(n); }

  // The run is over: the script or its length ended it, or an NMT stop came from the bus.
  bool done() const { return done_ || fw_.node().stop_requested(); }
  bool drive_heard() const { return fw_.node().drive_heard(); }  // a valid drive heartbeat came
  bool failed() const { return !failure_.empty(); }
  const std::string& failure() const { return failure_; }
  bool completed() const { return completed_; }  // script: the trajectory ran to its end
  std::uint32_t tick() const { return tick_; }
  const SessionStats& stats() const { return fw_.node().stats(); }
  const Log& rows() const { return rows_; }
  const std::vector<TickTrace>& trace() const { return trace_; }
  // Room for n ticks of rows and trace before the run: no reallocation (a copy of megabytes,
  // hundreds of milliseconds of page faults inside UML) in a real-time loop.
  void reserve_rows(std::size_t n) {
    rows_.reserve(n);
    trace_.reserve(n);
  }
  control::Controller<S>& controller() { return fw_.controller(); }
  const control::Controller<S>& controller() const { return fw_.controller(); }
  node::Node<S>& node() { return fw_.node(); }
  const node::Node<S>& node() const { return fw_.node(); }
  std::uint16_t statusword() const { return fw_.node().statusword(); }

 private:
  static robot::StdParams arm_params_of(const robot::Description& desc, const SessionConfig& cfg) {
    return cfg.use_arm_params ? cfg.arm_params : robot::arm_parameters(desc);
  }

  static node::ControllerSetup controller_setup(const SessionConfig& cfg,
                                                const JointVec<double>& pose) {
    node::ControllerSetup s;
    s.method = cfg.method;
    s.gain_pose_rad = pose;
    s.encoder_zero_counts = cfg.encoder_zero_counts;
    s.watchdog_ticks = cfg.feedback_timeout_ticks;
    return s;
  }

  static node::NodeConfig node_config(const SessionConfig& cfg) {
    node::NodeConfig n;
    n.status_period_ticks = cfg.status_period_ticks;
    n.heartbeat_period_ticks = cfg.heartbeat_period_ticks;
    n.expect_torque_actual = cfg.expect_torque_actual;
    n.feed_on_enable = !cfg.scripted;  // command mode: a bus enable queues the points
    return n;
  }

  bool feed() { return fw_.feeder().feed(controller().queue()); }

  void run_script() {
    control::Controller<S>& ctrl = controller();
    node::QueueFeeder& feeder = fw_.feeder();
    const control::State s = ctrl.state();
    if (!cfg_.scripted) {
      // The host plant has no holding brake: enable once, after the first valid read, so the
      // arm does not fall while it waits for a client; then only bus commands act.
      if (cfg_.auto_enable && phase_ == Phase::kBoot && s == control::State::kDisabled) {
        phase_ = Phase::kDone;
        if (ctrl.enable() == control::Refusal::kNone) {
          feeder.begin();
          feed();
        }
        return;
      }
      // Keep the queue topped up while a trajectory is pending or running.
      if (s == control::State::kHolding || s == control::State::kTracking)
        feed();
      else
        feeder.stop();
      return;
    }
    switch (phase_) {
      case Phase::kBoot:
        if (s == control::State::kDisabled) {
          if (ctrl.enable() != control::Refusal::kNone)
            return fail("enable refused");
          phase_ = Phase::kSettle;
          count_ = 0;
        }
        break;
      case Phase::kSettle:
        if (++count_ >= static_cast<std::uint32_t>(cfg_.settle_s / kTick_s + 0.5)) {
          feeder.begin();
          if (!feed())
            return fail("a joint point is outside the Q3.28 range");
          const control::Refusal r = ctrl.start();
          if (r != control::Refusal::kNone)
            return fail(std::string("start refused: ") + control::to_string(r));
          phase_ = Phase::kTrack;
        }
        break;
      case Phase::kTrack:
        feed();
        if (s != control::State::kTracking) {
          completed_ = s == control::State::kHolding;
          if (!completed_)
            failure_ = std::string("trajectory ended in state ") + control::to_string(s);
          phase_ = Phase::kAfter;
          count_ = 0;
          if (cfg_.after_stop_s <= 0.0 && cfg_.max_ticks == 0u)
            done_ = true;
        }
        break;
      case Phase::kAfter:
        if (++count_ >= static_cast<std::uint32_t>(cfg_.after_stop_s / kTick_s + 0.5) &&
            cfg_.max_ticks == 0u)
          done_ = true;
        break;
      case Phase::kDone:
        break;
    }
  }

  void fail(const std::string& why) {
    failure_ = why;
    done_ = cfg_.max_ticks == 0u;  // a run of fixed length goes on (and shows the reaction)
    phase_ = Phase::kDone;
  }

  void record_row() {
    const auto& st = controller().status();
    LogRow row;
    row.state = static_cast<std::uint8_t>(st.state);
    row.fault_code = static_cast<std::uint16_t>(st.faults & 0xFFFFu);
    row.q_ref_rad = st.q_ref_rad.template cast<double>();
    row.qd_ref_rad_s = st.qd_ref_rad_s.template cast<double>();
    row.qdd_ref_rad_s2 = st.qdd_ref_rad_s2.template cast<double>();
    row.q_meas_rad = st.q_rad.template cast<double>();
    row.tau_pd_Nm = st.torque.pd.template cast<double>();
    const control::FeedforwardTerms<S> ff = controller().feedforward_terms(terms_ws_);
    row.tau_gravity_Nm = ff.gravity.template cast<double>();
    row.tau_inertial_Nm = ff.inertial.template cast<double>();
    row.tau_coriolis_Nm = ff.coriolis.template cast<double>();
    row.tau_friction_Nm = ff.friction.template cast<double>();
    row.tau_command_Nm = st.torque.command.template cast<double>();
    if (fw_.node().torque_ready()) {
      const can::DriveTorque& t = fw_.node().torque_actual();
      for (std::size_t j = 0; j < kNumJoints; ++j)
        row.motor_torque_actual_Nm(static_cast<Eigen::Index>(j)) =
            static_cast<double>(t.torque_actual_uNm[j]) * 1e-6;
    }
    rows_.push_back(row);
  }

  enum class Phase : std::uint8_t { kBoot, kSettle, kTrack, kAfter, kDone };

  SessionConfig cfg_;
  std::vector<JointVec<double>> q_points_;  // the feeder's points: declared before fw_
  node::Firmware<S> fw_;
  robot::RneaData<S> terms_ws_;  // the log's split of the feedforward (not the tick's workspace)
  EventLines lines_;
  Log rows_;
  std::vector<TickTrace> trace_;
  std::uint32_t tick_ = 0;
  Phase phase_ = Phase::kBoot;
  std::uint32_t count_ = 0;
  bool done_ = false;
  bool completed_ = false;
  std::string failure_;
};

// A fixed-step cycle counter for lockstep runs (stage timers count a budget, not wall time).
struct LockstepCycles {
  std::uint32_t cycles = 0;
  std::uint32_t cycle_count() { return cycles; }
};

// ---- The whole run in one process over the in-memory bus (same protocol path as vcan) ----

struct BusRunConfig {
  SessionConfig session;
  bool use_float = true;  // controller scalar: float (the M4F variant) or double
  // The Simbody plant (ffdrive-plant uses the defaults with its --seed and --payload-kg).
  PlantConfig plant;
  // The controller's (and the plant's nominal) description; nullptr: robot::nominal().
  const robot::Description* description = nullptr;
  DriveNodeConfig drive;
  bool rigid_plant = false;  // tests: the rigid forward-dynamics plant instead of Simbody
  hal::Log* log = nullptr;   // the firmware session's event log (FirmwareSession::set_log)
  int rigid_substeps = 10;   // its RK4 steps per tick
};

struct BusRunResult {
  bool ok = false;  // ran to its end (script done) without a protocol failure
  bool completed = false;
  std::string message;
  Log controller_rows, plant_rows, log;  // halves and merged
  SessionStats session;
  DriveNodeStats drive;
  control::State final_state = control::State::kBoot;
  std::uint32_t final_faults = 0, final_fault_history = 0, saturated_ticks = 0;
};

BusRunResult run_over_memory_bus(const std::vector<JointVec<double>>& q_points,
                                 const BusRunConfig& config);

// run_experiment (sim/experiment.hpp) over the in-memory bus: the same hold, path and hold,
// every tick through the CAN protocol (µN·m torques on the wire, split into PD and offset).
// Fills log, completed, message and gains; final_status carries state, faults and counters
// only. The controller gets controller_payload (and arm_params when use_arm_params); a lumped
// whole model (use_model_params) is not supported over the bus: refused.
ExperimentResult run_experiment_over_bus(const std::vector<JointVec<double>>& q_points,
                                         const ExperimentConfig& config);

}  // namespace ffdrive::sim
