#pragma once
// The firmware's CAN node (node 0x10, docs/protocol.md): the controller core on the bus. SYNC
// producer, feedback acceptance (sequence, SYNC counter), the command RPDO with the controlword
// policy and the feedforward as torque offset, client commands and their replies, status TPDO,
// heartbeat, NMT, EMCY, the CAN bus state and the event log. Header-only like the rest of the
// core: no heap, no exceptions or RTTI, no text formatting, bounded work per frame. It reads no
// clock: the tick number comes with begin_tick(), the stage timers' cycle counter with
// finish_tick(). Works on any hal::CanPort; the caller decides when a tick happens (lockstep:
// when the feedback has come; real time: on a timer):
//
//   node.begin_tick(k);              // SYNC k
//   ... node.drain() until node.feedback_ready() or the tick's deadline ...
//   node.finish_tick(clock);         // controller tick on the feedback, RPDO k, status and
//                                    // heartbeat when due, events to the sink
//
// Error frames (receive() answering kError) are counted and skipped: never handled, never fed
// to the watchdog, and never a reason to stop reading the frames queued behind them. After
// each error frame and after each drain the port's bus_state() is compared with the last one
// seen; a change goes out as one EMCY (bus_state_emcy) and the statusword carries kWarning
// while the controller is not error-active. Bus-off latches nothing by itself: if the frames
// really stop, the feedback watchdog does (kWatchdog, category 1).
//
// Feedback watchdog: a tick without the feedback answering its SYNC is run with
// TickInput::feedback_fresh = false: the controller coasts on the last speed and latches
// kWatchdog after watchdog_ticks of it (stop category 1). Only the drive's feedback TPDO for
// the current SYNC counts as fresh: commands, status, a late or duplicated feedback do not.

#include <array>
#include <cstdint>

#include "ffdrive/can/codec.hpp"
#include "ffdrive/control/controller.hpp"
#include "ffdrive/hal/hal.hpp"
#include "ffdrive/node/bus_state.hpp"
#include "ffdrive/node/events.hpp"
#include "ffdrive/node/feeder.hpp"

namespace ffdrive::node {

struct NodeConfig {
  std::uint32_t status_period_ticks = 10;      // firmware status TPDO (100 Hz); 0: none
  std::uint32_t heartbeat_period_ticks = 100;  // heartbeat (10 Hz); 0: none
  // The drive maps its torque-actual TPDO2 (0x281, identification runs): a lockstep caller
  // waits for it too (inputs_ready()).
  bool expect_torque_actual = false;
  // An enable command from the bus starts the queue feeder from its first point (command
  // mode: nothing else moves the state machine).
  bool feed_on_enable = false;
};

struct NodeStats {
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

// The CiA 402 statusword of the firmware (0x190 and 0x590; docs/protocol.md) for a controller
// state, the saturation flag, a late-feedback run and the CAN controller's state.
constexpr std::uint16_t firmware_statusword(control::State state, bool saturated,
                                            bool feedback_late, bool bus_error_active) {
  using namespace can::sw;
  std::uint16_t w = kRemote;
  constexpr std::uint16_t kOn =
      kReadyToSwitchOn | kSwitchedOn | kOperationEnabled | kVoltageEnabled;
  switch (state) {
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
  if (saturated)
    w |= kInternalLimit | kWarning;
  if (feedback_late)
    w |= kFeedbackLate | kWarning;
  if (!bus_error_active)
    w |= kWarning;  // the CAN controller counts errors (warning, passive) or was bus-off
  return w;
}

template <typename S>
class Node {
 public:
  // `ctrl` and `feeder` (nullptr: none) outlive the node: firmware.hpp owns all three.
  Node(hal::CanPort& port, control::Controller<S>& ctrl, const NodeConfig& cfg,
       QueueFeeder* feeder = nullptr)
      : port_(port), ctrl_(ctrl), cfg_(cfg), feeder_(feeder) {}
  Node(const Node&) = delete;
  Node& operator=(const Node&) = delete;

  // The boot-up heartbeat: the node is on the bus.
  void boot() { send_heartbeat(can::kHbBootUp); }

  // Where the node posts its events (EventCode): each fault as it latches (with its bit), the
  // hold ending in torque off, the quick stop handed to the drive and back, faults cleared,
  // the CAN bus state. nullptr: no log.
  void set_event_sink(hal::EventSink* sink) { sink_ = sink; }

  // ---- The tick, in three calls ----

  // SYNC of tick `tick` (the caller's tick counter: 0, 1, 2, ...).
  void begin_tick(std::uint32_t tick) {
    tick_ = tick;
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

  // The controller's tick on this SYNC's feedback (or none), the command RPDO, the events,
  // then the status TPDO and the heartbeat when due.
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
    ++stats_.ticks;
    const std::uint32_t done = tick_ + 1u;  // ticks completed, this one included
    if (cfg_.status_period_ticks != 0u && done % cfg_.status_period_ticks == 0u)
      send_status();
    if (cfg_.heartbeat_period_ticks != 0u && done % cfg_.heartbeat_period_ticks == 0u)
      send_heartbeat(can::kHbOperational);
  }

  // Tells every node the run is over (NMT stop). False when the port did not take the frame.
  bool send_stop() {
    can::Frame f;
    if (can::encode(can::Nmt{can::kNmtStop, 0}, f) != can::Reject::kNone)
      return false;
    return send(f);
  }

  // One received frame (drain() calls it for each; a harness may call it directly).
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
        // NMT stop to this node (or all): the run ends after this tick.
        if (m.command == can::kNmtStop && (m.node == 0u || m.node == can::kFirmwareNode))
          stop_requested_ = true;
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

  hal::CanBusState bus_state() const { return bus_.state(); }
  bool feedback_ready() const { return have_feedback_; }
  // Everything a lockstep tick waits for: the feedback, and the torque actual when expected.
  bool inputs_ready() const {
    return have_feedback_ && (!cfg_.expect_torque_actual || have_torque_);
  }
  bool torque_ready() const { return have_torque_; }
  // The drive's torque actual of this tick's SYNC (valid while torque_ready()).
  const can::DriveTorque& torque_actual() const { return torque_; }
  bool stop_requested() const { return stop_requested_; }  // an NMT stop came
  bool drive_heard() const { return drive_heard_; }        // a valid heartbeat of the drive came
  bool quick_stop() const { return quick_stop_; }          // the drive holds on its own
  std::uint16_t last_controlword() const { return last_controlword_; }
  std::uint32_t tick() const { return tick_; }
  const NodeStats& stats() const { return stats_; }
  const NodeConfig& config() const { return cfg_; }
  std::uint16_t statusword() const {
    const auto& st = ctrl_.status();
    return firmware_statusword(st.state, st.saturated_mask != 0u, late_run_ != 0u,
                               bus_.error_active());
  }
  control::Controller<S>& controller() { return ctrl_; }
  const control::Controller<S>& controller() const { return ctrl_; }

 private:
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

  static constexpr std::uint16_t saturate16(std::uint32_t v) {
    return static_cast<std::uint16_t>(v > 0xFFFFu ? 0xFFFFu : v);
  }

  void post(EventCode c, std::uint32_t a0 = 0, std::uint32_t a1 = 0) {
    if (sink_ != nullptr)
      sink_->post(make_event(c, tick_, a0, a1));
  }

  // The controlword policy and the RPDO of this tick (docs/protocol.md, 0x201).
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

  // The tick's events, and one EMCY when a fault latched.
  void report_faults() {
    const auto& st = ctrl_.status();
    const std::uint32_t faults = st.faults;
    const std::uint32_t latched = faults & ~reported_faults_;
    for (std::uint32_t b = 1; b != 0u; b <<= 1) {
      if ((latched & b) != 0u)
        post(EventCode::kFaultLatched, b, faults);
    }
    if (faults == 0u && reported_faults_ != 0u)
      post(EventCode::kFaultsCleared, static_cast<std::uint32_t>(st.state));
    if (st.fault_torque_off && !logged_torque_off_)
      post(EventCode::kFaultTorqueOff, faults);
    logged_torque_off_ = st.fault_torque_off;
    if (quick_stop_ != logged_quick_stop_)
      post(quick_stop_ ? EventCode::kQuickStopBegin : EventCode::kQuickStopEnd);
    logged_quick_stop_ = quick_stop_;
    if (bus_.state() != logged_bus_state_)
      post(EventCode::kBusState, static_cast<std::uint32_t>(bus_.state()));
    logged_bus_state_ = bus_.state();
    if (latched != 0u) {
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
    s.statusword = statusword();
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

  // A client command (0x610): the controller call, then exactly one reply (0x590).
  void execute(const can::Command& c) {
    ++stats_.commands;
    control::Refusal r = control::Refusal::kNone;
    switch (c.code) {
      case can::CommandCode::kEnable:
        r = ctrl_.enable();
        if (r == control::Refusal::kNone && cfg_.feed_on_enable && feeder_ != nullptr) {
          feeder_->begin();
          feeder_->feed(ctrl_.queue());
        }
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
    rep.statusword = statusword();
    rep.faults = static_cast<std::uint16_t>(ctrl_.status().faults & 0xFFFFu);
    can::Frame f;
    if (can::encode(rep, f) == can::Reject::kNone)
      send(f);
  }

  hal::CanPort& port_;
  control::Controller<S>& ctrl_;
  NodeConfig cfg_;
  QueueFeeder* feeder_ = nullptr;
  hal::EventSink* sink_ = nullptr;
  NodeStats stats_;
  BusStateMonitor bus_;
  std::uint32_t tick_ = 0;
  std::uint8_t sync_counter_ = 0;  // 0 before the first SYNC; then 1..240
  std::uint16_t tx_seq_ = 0, status_seq_ = 0;
  std::uint16_t last_controlword_ = 0;
  bool have_feedback_ = false;
  can::DriveFeedback feedback_;
  bool have_torque_ = false;
  can::DriveTorque torque_;
  std::array<std::uint32_t, kNumJoints> last_raw_{};
  std::uint32_t late_run_ = 0;
  bool quick_stop_ = false;  // the drive is asked to hold on its own (blind fault hold)
  bool drive_heard_ = false;
  bool stop_requested_ = false;
  bool emcy_this_tick_ = false;
  std::uint32_t reported_faults_ = 0;
  bool logged_torque_off_ = false, logged_quick_stop_ = false;
  hal::CanBusState logged_bus_state_ = hal::CanBusState::kErrorActive;
};

}  // namespace ffdrive::node
