#pragma once
// The firmware's side of the CAN protocol (host build of the firmware node, docs/protocol.md):
// the controller core, the SYNC producer, the drive's command RPDO, the command/reply service
// for outside clients, status TPDO, heartbeat and EMCY. Works on any hal::CanPort; the caller
// decides when a tick happens (lockstep: when the feedback has come; real time: on a timer):
//
//   session.begin_tick();            // SYNC k (plus status / heartbeat when due)
//   ... session.drain() until session.feedback_ready() or the tick's deadline ...
//   session.finish_tick();           // controller tick on the feedback, RPDO k
//
// Error frames (receive() answering kError) are counted and skipped: never handled, never fed
// to the watchdog, and never a reason to stop reading the frames queued behind them. After
// each error frame and after each drain the port's bus_state() is compared with the last one
// seen; a change goes out as one EMCY (sim::bus_state_emcy) and the statusword carries kWarning
// while the controller is not error-active. Bus-off latches nothing by itself: if the frames really
// stop, the feedback watchdog does (kWatchdog, category 1).
//
// Feedback watchdog: a tick without the feedback answering its SYNC is run with
// TickInput::feedback_fresh = false: the controller coasts on the last speed and latches
// kWatchdog after watchdog_ticks of it (stop category 1). Only the drive's feedback TPDO for
// the current SYNC counts as fresh: commands, status, a late or duplicated feedback do not.
//
// The optional script runs the experiment as ffdrive-sim does (sim/experiment.cpp): enable
// after the first valid read, hold settle_s, queue the points and start, hold after_stop_s.

#include <array>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "ffdrive/can/codec.hpp"
#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/hal/hal.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "ffdrive/sim/can_nodes.hpp"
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

struct SessionStats {
  std::uint32_t ticks = 0;
  std::uint32_t feedback_on_time = 0;
  std::uint32_t feedback_late = 0;     // ticks run on extrapolated counts
  std::uint32_t feedback_failed = 0;   // ticks with the encoder read reported failed
  std::uint32_t max_late_run = 0;      // longest run of consecutive late ticks
  std::uint32_t stale_feedback = 0;    // feedback for an older SYNC (arrived too late)
  std::uint32_t torque_on_time = 0;    // ticks with the drive's torque actual of their SYNC
  std::uint32_t torque_missing = 0;    // expected (expect_torque_actual) but not there
  std::uint32_t stale_torque = 0;      // torque actual for an older SYNC, or a duplicate
  std::uint32_t commands = 0;          // client commands executed
  std::uint32_t commands_refused = 0;  // executed but refused by the state machine
  std::uint32_t ignored = 0;           // protocol frames for other nodes
  std::uint32_t emcy_sent = 0;
  std::uint32_t drive_emcy = 0;  // EMCY frames received from the drive
  std::uint32_t send_failures = 0;
  std::uint32_t encode_failures = 0;  // an RPDO not encodable (never sent; zero torque sent)
  std::uint32_t deadline_misses = 0;  // reported by the caller's timer loop
  can::RejectCounters rejects;
  can::SeqTracker feedback_seq;
  BusStateStats bus;  // error frames skipped, bus-state changes and their EMCYs
};

template <typename S>
class FirmwareSession {
 public:
  FirmwareSession(hal::CanPort& port, const robot::Description& desc,
                  std::vector<JointVec<double>> q_points, const SessionConfig& cfg,
                  const JointVec<double>& gain_pose)
      : port_(port),
        cfg_(cfg),
        q_points_(std::move(q_points)),
        ctrl_(make_controller_config(desc, cfg, gain_pose),
              robot::make_rnea_model<S>(desc, arm_params_of(desc, cfg)),
              robot::link_parameters(arm_params_of(desc, cfg), kNumJoints - 1)) {
    // The load data at boot: a payload the controller refuses ends the run before it starts.
    const control::Refusal r = ctrl_.set_payload(cfg.payload);
    if (r != control::Refusal::kNone) {
      failure_ = std::string("the controller refused its payload: ") + control::to_string(r);
      done_ = true;
      phase_ = Phase::kDone;
    }
    send_heartbeat(can::kHbBootUp);
  }

  // Where the session writes one line per event a field engineer looks for: each fault as it
  // latches (name, stop category), the hold ending in torque off, the quick stop handed to the
  // drive and back, faults cleared, the CAN bus state. nullptr: no log.
  void set_log(hal::Log* log) { log_ = log; }

  // ---- The tick, in three calls ----

  void begin_tick() {
    sync_counter_ = can::next_sync_counter(sync_counter_);
    have_feedback_ = false;
    have_torque_ = false;
    emcy_this_tick_ = false;
    can::Frame f;
    if (can::encode(can::Sync{sync_counter_}, f) == can::Reject::kNone)
      send(f);
  }

  // Reads every frame pending on the port, past error frames, and reports each change of the
  // bus state (BusStateMonitor::read_all). Returns the protocol frames handled.
  int drain() {
    return bus_.read_all(
        port_, stats_.bus, [this](const can::Frame& f) { handle(f); },
        [this](const can::Emcy& e) {
          can::Frame out;
          if (can::encode(can::kFirmwareNode, e, out) == can::Reject::kNone &&
              port_.send(to_hal(out)) == hal::CanStatus::kOk) {
            ++stats_.bus.emcy_sent;
            ++stats_.emcy_sent;
          } else {
            ++stats_.send_failures;
          }
        });
  }

  hal::CanBusState bus_state() const { return bus_.state(); }

  bool feedback_ready() const { return have_feedback_; }
  // Everything a lockstep tick waits for: the feedback, and the torque actual when expected.
  bool inputs_ready() const {
    return have_feedback_ && (!cfg_.expect_torque_actual || have_torque_);
  }

  template <typename CycleCounter>
  void finish_tick(CycleCounter& clock) {
    control::TickInput in;
    in.tick = tick_;
    if (have_feedback_) {
      in.encoder_raw = feedback_.position_counts;
      // The drive removed torque on its own (fault / command timeout): the controller latches
      // kDriveFault and holds; send_command() resets the drive so the hold has torque.
      in.drive_fault = (feedback_.statusword & can::sw::kFault) != 0u;
      last_raw_ = in.encoder_raw;
      late_run_ = 0;
      ++stats_.feedback_on_time;
    } else {
      // No feedback for this SYNC (lost or late): the controller coasts on the last speed and
      // latches kWatchdog after its watchdog_ticks.
      in.encoder_raw = last_raw_;
      in.feedback_fresh = false;
      if (late_run_ < UINT32_MAX)
        ++late_run_;
      ++stats_.feedback_late;
    }
    if (late_run_ > stats_.max_late_run)
      stats_.max_late_run = late_run_;
    if (have_torque_)
      ++stats_.torque_on_time;
    else if (cfg_.expect_torque_actual)
      ++stats_.torque_missing;

    const control::TickOutput<S>& out = ctrl_.tick(in, clock);
    send_command(out);
    report_faults();
    if (cfg_.record_rows) {
      record_row();
      const auto& st = ctrl_.status();
      trace_.push_back(TickTrace{have_feedback_, st.stale_ticks,
                                 static_cast<std::uint8_t>(st.state), st.faults,
                                 last_controlword_});
    }
    ++tick_;
    ++stats_.ticks;
    if (cfg_.status_period_ticks != 0u && tick_ % cfg_.status_period_ticks == 0u)
      send_status();
    if (cfg_.heartbeat_period_ticks != 0u && tick_ % cfg_.heartbeat_period_ticks == 0u)
      send_heartbeat(can::kHbOperational);
    run_script();
    if (cfg_.max_ticks != 0u && tick_ >= cfg_.max_ticks)
      done_ = true;
  }

  // Tells every node the run is over (NMT stop): the plant program ends on it. False when the
  // port did not take the frame (link down, interface gone, queue full: see stop_until_sent).
  bool send_stop() {
    can::Frame f;
    if (can::encode(can::Nmt{can::kNmtStop, 0}, f) != can::Reject::kNone)
      return false;
    return send(f);
  }

  void handle(const can::Frame& f) {
    switch (f.id) {
      case can::kDriveFeedbackId: {
        can::DriveFeedback fb;
        const can::Reject r = can::decode(f, fb);
        if (r != can::Reject::kNone)
          return reject(f, r);
        stats_.feedback_seq.observe(fb.seq);
        if (fb.sync_counter != sync_counter_ || have_feedback_) {
          ++stats_.stale_feedback;  // for an older SYNC, or a duplicate: never fed to the tick
          return;
        }
        feedback_ = fb;
        have_feedback_ = true;
        return;
      }
      case can::kDriveTorqueId: {
        can::DriveTorque t;
        const can::Reject r = can::decode(f, t);
        if (r != can::Reject::kNone)
          return reject(f, r);
        if (t.sync_counter != sync_counter_ || have_torque_) {
          ++stats_.stale_torque;  // measured torque is telemetry: never fed to the controller
          return;
        }
        torque_ = t;
        have_torque_ = true;
        return;
      }
      case can::kFwCommandId: {
        can::Command c;
        const can::Reject r = can::decode(f, c);
        if (r != can::Reject::kNone)
          return reject(f, r);
        return execute(c);
      }
      case can::emcy_id(can::kDriveNode): {
        can::Emcy e;
        const can::Reject r = can::decode(f, can::kDriveNode, e);
        if (r != can::Reject::kNone)
          return reject(f, r);
        ++stats_.drive_emcy;
        return;
      }
      case can::heartbeat_id(can::kDriveNode): {
        can::Heartbeat hb;
        const can::Reject r = can::decode(f, can::kDriveNode, hb);
        if (r != can::Reject::kNone)
          return reject(f, r);
        drive_heard_ = true;
        return;
      }
      case can::kNmtId: {
        can::Nmt m;
        const can::Reject r = can::decode(f, m);
        if (r != can::Reject::kNone)
          return reject(f, r);
        // NMT stop to this node (or all): the run ends after this tick (host programs).
        if (m.command == can::kNmtStop && (m.node == 0u || m.node == can::kFirmwareNode))
          done_ = true;
        return;
      }
      case can::kSyncId:
      case can::kDriveCommandId:
      case can::kFwReplyId:
      case can::kFwStatusId:
        ++stats_.ignored;  // our own kinds of frames from someone else: not for us
        return;
      default:
        return reject(f, can::Reject::kUnknownId);
    }
  }

  void add_deadline_misses(std::uint32_t n) { stats_.deadline_misses += n; }

  bool done() const { return done_; }
  bool drive_heard() const { return drive_heard_; }  // a valid heartbeat of the drive came
  bool failed() const { return !failure_.empty(); }
  const std::string& failure() const { return failure_; }
  bool completed() const { return completed_; }  // script: the trajectory ran to its end
  std::uint32_t tick() const { return tick_; }
  const SessionStats& stats() const { return stats_; }
  const Log& rows() const { return rows_; }
  const std::vector<TickTrace>& trace() const { return trace_; }
  // Room for n ticks of rows and trace before the run: no reallocation (a copy of megabytes,
  // hundreds of milliseconds of page faults inside UML) in a real-time loop.
  void reserve_rows(std::size_t n) {
    rows_.reserve(n);
    trace_.reserve(n);
  }
  control::Controller<S>& controller() { return ctrl_; }
  const control::Controller<S>& controller() const { return ctrl_; }
  std::uint16_t statusword() const { return make_statusword(); }

 private:
  static robot::StdParams arm_params_of(const robot::Description& desc, const SessionConfig& cfg) {
    return cfg.use_arm_params ? cfg.arm_params : robot::arm_parameters(desc);
  }

  static control::ControllerConfig<S> make_controller_config(const robot::Description& desc,
                                                             const SessionConfig& cfg,
                                                             const JointVec<double>& pose) {
    const control::Gains<double> gd = control::place_gains<double>(desc, pose);
    control::Gains<S> g;
    g.kp_Nm_per_rad = gd.kp_Nm_per_rad.template cast<S>();
    g.kd_Nms_per_rad = gd.kd_Nms_per_rad.template cast<S>();
    control::ControllerConfig<S> c = control::make_config<S>(desc, g, cfg.method);
    for (std::size_t j = 0; j < kNumJoints; ++j)
      c.zero_counts[j] = cfg.encoder_zero_counts[j];
    if (cfg.feedback_timeout_ticks != 0u)
      c.watchdog_ticks = cfg.feedback_timeout_ticks;
    return c;
  }

  bool send(const can::Frame& f) {
    if (port_.send(to_hal(f)) == hal::CanStatus::kOk)
      return true;
    ++stats_.send_failures;
    return false;
  }

  void send_heartbeat(std::uint8_t state) {
    can::Frame f;
    if (can::encode(can::kFirmwareNode, can::Heartbeat{state}, f) == can::Reject::kNone)
      send(f);
  }

  static std::uint16_t saturate16(std::uint32_t v) {
    return static_cast<std::uint16_t>(v > 0xFFFFu ? 0xFFFFu : v);
  }

  std::uint16_t make_statusword() const {
    using namespace can::sw;
    const auto& st = ctrl_.status();
    std::uint16_t w = kRemote;
    constexpr std::uint16_t kOn =
        kReadyToSwitchOn | kSwitchedOn | kOperationEnabled | kVoltageEnabled;
    switch (st.state) {
      case control::State::kBoot:
        w |= kSwitchOnDisabled;
        break;
      case control::State::kDisabled:
        w |= kReadyToSwitchOn | kQuickStopOff;
        break;
      case control::State::kHolding:
        w |= kOn | kQuickStopOff | kTargetReached;
        break;
      case control::State::kTracking:
        w |= kOn | kQuickStopOff | kTracking;
        break;
      case control::State::kStopping:
        w |= kOn;  // quick-stop bit 0: the stop ramp runs
        break;
      case control::State::kFault:
        w |= kFault;
        break;
    }
    if (st.saturated_mask != 0u)
      w |= kInternalLimit | kWarning;
    if (late_run_ != 0u)
      w |= kFeedbackLate | kWarning;
    if (!bus_.error_active())
      w |= kWarning;  // the CAN controller counts errors (warning, passive) or was bus-off
    return w;
  }

  void send_command(const control::TickOutput<S>& out) {
    const auto& st = ctrl_.status();
    can::DriveCommand c;
    c.seq = tx_seq_++;
    c.sync_counter = sync_counter_;
    // Blind (feedback lost, watchdog latched) during the category-1 hold: the firmware cannot
    // brake an arm it cannot see, the drive can — quick stop on its own encoders, with the
    // hold's feedforward (gravity) as its torque offset. Kept until the fault is cleared or
    // the hold ends in torque off (then shutdown: the drive's brakes take the arm).
    const bool fault_hold = st.state == control::State::kFault && !st.fault_torque_off;
    if (!fault_hold)
      quick_stop_ = false;
    else if (!have_feedback_ && (st.faults & control::bits(control::Fault::kWatchdog)) != 0u)
      quick_stop_ = true;
    // Torque wanted: enable operation (or the quick stop). Not wanted any more — disabled, or
    // the fault reaction ended in torque off — the drive is told at once, not after the
    // controller's ramp to zero: "shutdown" makes it hold its torque while its holding brakes
    // close, then remove it (the arm never hangs on a ramp); a category-0 fault sends "disable
    // voltage": torque off at once, the brakes close on their own.
    const bool producing = control::torque_enabled(st.state) || fault_hold;
    if (producing && out.power_stage_on)
      c.controlword = quick_stop_ ? can::kCwQuickStop : can::kCwEnableOperation;
    else if (st.state == control::State::kFault && control::any_category0(st.faults))
      c.controlword = can::kCwDisableVoltage;
    else
      c.controlword = can::kCwShutdown;
    if (out.power_stage_on && have_feedback_ && (feedback_.statusword & can::sw::kFault) != 0u) {
      c.controlword = can::kCwFaultReset;  // CiA 402 fault reset; enable follows next tick
    }
    bool ok = true;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const auto i = static_cast<Eigen::Index>(j);
      // Feedforward of the method (joint side) as the drive's torque offset, motor side.
      const S ff = st.torque.feedforward(i);
      const S ff_motor = out.power_stage_on ? ff / ctrl_.config().gear_ratio(i) : S(0);
      const S ff_signed = ctrl_.config().direction[j] < 0 ? -ff_motor : ff_motor;
      std::int32_t total = 0, offset = 0;
      ok = ok && can::torque_to_uNm(out.motor_torque_Nm[j], total) == can::Reject::kNone &&
           can::torque_to_uNm(ff_signed, offset) == can::Reject::kNone;
      // target = saturated command − offset: target + offset is the command, exactly.
      const std::int64_t target = static_cast<std::int64_t>(total) - offset;
      if (target > can::kMaxTorque_uNm || target < -can::kMaxTorque_uNm)
        ok = false;
      c.target_torque_uNm[j] = static_cast<std::int32_t>(ok ? target : 0);
      c.torque_offset_uNm[j] = ok ? offset : 0;
    }
    can::Frame f;
    if (!ok || can::encode(c, f) != can::Reject::kNone) {
      // Nothing unrepresentable goes on the wire: the drive gets zero torque, power off.
      ++stats_.encode_failures;
      c.controlword = can::kCwShutdown;
      c.target_torque_uNm = {};
      c.torque_offset_uNm = {};
      if (can::encode(c, f) != can::Reject::kNone)
        return;
    }
    last_controlword_ = c.controlword;
    send(f);
  }

  void reject(const can::Frame& f, can::Reject r) {
    stats_.rejects.count(r);
    if (emcy_this_tick_)
      return;  // one EMCY per tick at most: a flood of bad frames must not flood the bus
    emcy_this_tick_ = true;
    const can::Emcy e = can::rejection_emcy(f, r, stats_.rejects.total);
    can::Frame out;
    if (can::encode(can::kFirmwareNode, e, out) == can::Reject::kNone) {
      send(out);
      ++stats_.emcy_sent;
    }
  }

  void report_faults() {
    const auto& st = ctrl_.status();
    const std::uint32_t faults = st.faults;
    const std::uint32_t latched = faults & ~reported_faults_;
    for (std::uint32_t b = 1; b != 0u; b <<= 1) {
      if ((latched & b) == 0u)
        continue;
      const auto f = static_cast<control::Fault>(b);
      log("fault latched: %s (stop category %d), active faults 0x%03x", control::to_string(f),
          static_cast<int>(control::stop_category(f)), static_cast<unsigned>(faults));
    }
    if (faults == 0u && reported_faults_ != 0u)
      log("faults cleared (state %s)", control::to_string(st.state));
    if (st.fault_torque_off && !logged_torque_off_)
      log("fault reaction ends in torque off (cause persists: 0x%03x)",
          static_cast<unsigned>(faults));
    logged_torque_off_ = st.fault_torque_off;
    if (quick_stop_ != logged_quick_stop_)
      log(quick_stop_ ? "blind hold: quick stop handed to the drive (feedback missing)"
                      : "quick stop ended: the firmware's commands apply again");
    logged_quick_stop_ = quick_stop_;
    if (bus_.state() != logged_bus_state_)
      log("CAN bus state: %s", hal::to_string(bus_.state()));
    logged_bus_state_ = bus_.state();
    if ((faults & ~reported_faults_) != 0u) {
      can::Emcy e;
      e.error_code = can::kEmcyDeviceSpecific;
      e.error_register = 0x01;
      e.frame_id = static_cast<std::uint16_t>(faults & 0xFFFFu);
      e.count = saturate16(stats_.rejects.total);
      can::Frame out;
      if (can::encode(can::kFirmwareNode, e, out) == can::Reject::kNone) {
        send(out);
        ++stats_.emcy_sent;
      }
    }
    reported_faults_ = faults;
  }

  void send_status() {
    const auto& st = ctrl_.status();
    can::FwStatus s;
    s.seq = status_seq_++;
    s.state = static_cast<std::uint8_t>(st.state);
    s.method = static_cast<std::uint8_t>(st.method);
    s.statusword = make_statusword();
    s.last_refusal = static_cast<std::uint8_t>(st.last_refusal);
    s.saturated_mask = st.saturated_mask;
    s.faults = st.faults & can::kFaultBitsMask;
    s.tick = st.tick;
    s.bad_frames = saturate16(stats_.rejects.total);
    s.deadline_misses = saturate16(stats_.deadline_misses);
    can::Frame f;
    if (can::encode(s, f) == can::Reject::kNone)
      send(f);
  }

  void execute(const can::Command& c) {
    ++stats_.commands;
    control::Refusal r = control::Refusal::kNone;
    switch (c.code) {
      case can::CommandCode::kEnable:
        r = ctrl_.enable();
        if (r == control::Refusal::kNone && !cfg_.scripted)
          begin_feeding();
        break;
      case can::CommandCode::kDisable:
        r = ctrl_.disable();
        break;
      case can::CommandCode::kStart:
        r = ctrl_.start();
        break;
      case can::CommandCode::kStop:
        r = ctrl_.stop();
        break;
      case can::CommandCode::kSetMethod:
        r = ctrl_.set_method(static_cast<control::Method>(c.argument));
        break;
      case can::CommandCode::kClearFault:
        r = ctrl_.clear_fault();
        break;
      case can::CommandCode::kStatusRequest:
        break;
      case can::CommandCode::kSetPayload:
        r = ctrl_.set_payload(can::payload_from_wire(c.payload));
        break;
    }
    if (r != control::Refusal::kNone)
      ++stats_.commands_refused;
    can::Reply rep;
    rep.code = static_cast<std::uint8_t>(c.code);
    rep.token = c.token;
    rep.result = static_cast<std::uint8_t>(r);
    rep.state = static_cast<std::uint8_t>(ctrl_.state());
    rep.statusword = make_statusword();
    rep.faults = static_cast<std::uint16_t>(ctrl_.status().faults & 0xFFFFu);
    can::Frame f;
    if (can::encode(rep, f) == can::Reject::kNone)
      send(f);
  }

  void begin_feeding() {
    next_point_ = 0;
    feeding_ = !q_points_.empty();
    feed();
  }

  // Producer side of the controller's queue: as many points as it takes now.
  bool feed() {
    while (feeding_ && next_point_ < q_points_.size()) {
      traj::QueuedPoint p;
      std::size_t bad = 0;
      if (traj::rad_to_q28(q_points_[next_point_], p.q_q28, &bad) != traj::AngleStatus::kOk)
        return false;
      p.last = next_point_ + 1 == q_points_.size();
      if (ctrl_.queue().push(p) != traj::RingStatus::kOk)
        break;
      ++next_point_;
    }
    return true;
  }

  void run_script() {
    const control::State s = ctrl_.state();
    if (!cfg_.scripted) {
      // The host plant has no holding brake: enable once, after the first valid read, so the
      // arm does not fall while it waits for a client; then only bus commands act.
      if (cfg_.auto_enable && phase_ == Phase::kBoot && s == control::State::kDisabled) {
        phase_ = Phase::kDone;
        if (ctrl_.enable() == control::Refusal::kNone)
          begin_feeding();
        return;
      }
      // Keep the queue topped up while a trajectory is pending or running.
      if (s == control::State::kHolding || s == control::State::kTracking)
        feed();
      else
        feeding_ = false;
      return;
    }
    switch (phase_) {
      case Phase::kBoot:
        if (s == control::State::kDisabled) {
          if (ctrl_.enable() != control::Refusal::kNone)
            return fail("enable refused");
          phase_ = Phase::kSettle;
          count_ = 0;
        }
        break;
      case Phase::kSettle:
        if (++count_ >= static_cast<std::uint32_t>(cfg_.settle_s / kTick_s + 0.5)) {
          next_point_ = 0;
          feeding_ = true;
          if (!feed())
            return fail("a joint point is outside the Q3.28 range");
          const control::Refusal r = ctrl_.start();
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
    const auto& st = ctrl_.status();
    LogRow row;
    row.state = static_cast<std::uint8_t>(st.state);
    row.fault_code = static_cast<std::uint16_t>(st.faults & 0xFFFFu);
    row.q_ref_rad = st.q_ref_rad.template cast<double>();
    row.qd_ref_rad_s = st.qd_ref_rad_s.template cast<double>();
    row.qdd_ref_rad_s2 = st.qdd_ref_rad_s2.template cast<double>();
    row.q_meas_rad = st.q_rad.template cast<double>();
    row.tau_pd_Nm = st.torque.pd.template cast<double>();
    const control::FeedforwardTerms<S> ff = ctrl_.feedforward_terms(terms_ws_);
    row.tau_gravity_Nm = ff.gravity.template cast<double>();
    row.tau_inertial_Nm = ff.inertial.template cast<double>();
    row.tau_coriolis_Nm = ff.coriolis.template cast<double>();
    row.tau_friction_Nm = ff.friction.template cast<double>();
    row.tau_command_Nm = st.torque.command.template cast<double>();
    if (have_torque_) {
      for (std::size_t j = 0; j < kNumJoints; ++j)
        row.motor_torque_actual_Nm(static_cast<Eigen::Index>(j)) =
            static_cast<double>(torque_.torque_actual_uNm[j]) * 1e-6;
    }
    rows_.push_back(row);
  }

  enum class Phase : std::uint8_t { kBoot, kSettle, kTrack, kAfter, kDone };

  hal::CanPort& port_;
  SessionConfig cfg_;
  std::vector<JointVec<double>> q_points_;
  control::Controller<S> ctrl_;
  robot::RneaData<S> terms_ws_;  // the log's split of the feedforward (not the tick's workspace)
  SessionStats stats_;
  BusStateMonitor bus_;
  Log rows_;
  std::vector<TickTrace> trace_;
  std::uint16_t last_controlword_ = 0;
  std::uint32_t tick_ = 0;
  std::uint8_t sync_counter_ = 0;  // 0 before the first SYNC; then 1..240
  std::uint16_t tx_seq_ = 0, status_seq_ = 0;
  bool have_feedback_ = false;
  can::DriveFeedback feedback_;
  bool have_torque_ = false;
  can::DriveTorque torque_;
  bool quick_stop_ = false;  // the drive is asked to hold on its own (blind fault hold)
  bool drive_heard_ = false;
  hal::Log* log_ = nullptr;
  bool logged_torque_off_ = false, logged_quick_stop_ = false;
  hal::CanBusState logged_bus_state_ = hal::CanBusState::kErrorActive;

  // "tick N: <message>" into the log, if there is one (host side: never inside the tick).
  template <typename... Args>
  void log(const char* fmt, Args... args) {
    if (log_ == nullptr)
      return;
    char msg[160];
    if constexpr (sizeof...(Args) == 0)
      std::snprintf(msg, sizeof msg, "%s", fmt);
    else
      std::snprintf(msg, sizeof msg, fmt, args...);
    char line[192];
    std::snprintf(line, sizeof line, "tick %u: %s", static_cast<unsigned>(tick_), msg);
    log_->write(line);
  }
  std::array<std::uint32_t, kNumJoints> last_raw_{};
  std::uint32_t late_run_ = 0;
  bool emcy_this_tick_ = false;
  std::uint32_t reported_faults_ = 0;
  Phase phase_ = Phase::kBoot;
  std::uint32_t count_ = 0;
  std::size_t next_point_ = 0;
  bool feeding_ = false;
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
