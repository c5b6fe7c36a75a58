#pragma once
// The plant's side of the CAN protocol (host only): the six-axis drive device, node 1
// (docs/protocol.md). Works on any hal::CanPort: the in-memory bus in-process, SocketCAN
// between the two programs, so both runs take the same protocol path.
//
// On the command answering SYNC k the drive applies its torque (target + offset) and the plant
// runs the millisecond up to SYNC k+1 at once; on SYNC k+1 the latched encoders go out in the
// feedback TPDO straight away. When no command came for SYNC k, SYNC k+1 runs the millisecond
// on the previous command (held) before answering; after `command_timeout_syncs` SYNCs without
// one the drive removes torque (a latched drive fault, cleared by controlword 0x0080). The
// plant's time is the SYNC count. Until the first "enable operation" the drive's holding
// brakes hold the arm (the plant keeps the holding torque of its reset); afterwards a drive
// that is not enabled closes its holding brakes (DriveTuning::brake_engage_ms; on "shutdown"
// it holds its torque until they are closed) and gives zero torque. "Quick stop" (0x0002)
// makes it hold each axis on its own motor encoder (docs/protocol.md).

#include <array>
#include <cstdint>
#include <string>

#include "ffdrive/can/codec.hpp"
#include "ffdrive/hal/hal.hpp"
#include "ffdrive/node/bus_state.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/sim/log.hpp"

namespace ffdrive::sim {

class Plant;
class RigidPlant;

// The frame conversion and the bus-state reporting are the core's (node/bus_state.hpp): the
// drive node here reports its CAN controller's state exactly as the firmware node does.
using node::bus_state_emcy;
using node::BusStateMonitor;
using node::BusStateStats;
using node::from_hal;
using node::to_hal;

// What the drive node needs from a simulated arm.
class DrivePlant {
 public:
  virtual ~DrivePlant() = default;
  virtual void set_motor_torque(const JointVec<double>& motor_torque_Nm) = 0;
  virtual void advance_1ms() = 0;
  virtual std::array<std::uint32_t, kNumJoints> encoders() const = 0;
  virtual std::uint8_t saturated_mask() const = 0;
  // What the current loops deliver now (motor side): the drive's measured torque.
  virtual JointVec<double> motor_torque_actual_Nm() const = 0;
  // The holding brakes on the motor shafts (engaged: held where they are). A plant without
  // brakes ignores it.
  virtual void set_brakes(const std::array<bool, kNumJoints>& /*engaged*/) {}
  virtual void record(LogRow& row) const = 0;  // the plant's half of a log row
};

class SimbodyDrivePlant final : public DrivePlant {
 public:
  explicit SimbodyDrivePlant(Plant& p) : plant_(p) {}
  void set_motor_torque(const JointVec<double>& motor_torque_Nm) override;
  void advance_1ms() override;
  std::array<std::uint32_t, kNumJoints> encoders() const override;
  std::uint8_t saturated_mask() const override;
  JointVec<double> motor_torque_actual_Nm() const override;
  void set_brakes(const std::array<bool, kNumJoints>& engaged) override;
  void record(LogRow& row) const override;

 private:
  Plant& plant_;
};

// The rigid forward-dynamics plant (fast tests): gear ratios from the description.
class RigidDrivePlant final : public DrivePlant {
 public:
  RigidDrivePlant(RigidPlant& p, const robot::Description& d) : plant_(p), desc_(d) {}
  void set_motor_torque(const JointVec<double>& motor_torque_Nm) override;
  void advance_1ms() override;
  std::array<std::uint32_t, kNumJoints> encoders() const override;
  std::uint8_t saturated_mask() const override { return 0; }
  JointVec<double> motor_torque_actual_Nm() const override;
  void set_brakes(const std::array<bool, kNumJoints>& engaged) override;
  void record(LogRow& row) const override;

 private:
  RigidPlant& plant_;
  const robot::Description& desc_;
  JointVec<double> torque_joint_Nm_ = JointVec<double>::Zero();
  double time_s_ = 0.0;
};

// The drive's commissioning, per axis on the motor side:
//  - its own hold for a quick stop (controlword 0x0002): τ_m = offset + kp·(θ₀ − θ) − kd·ω on
//    its motor encoder, θ₀ where the quick stop began, peak-limited (saturation counted);
//  - its torque slew limit, the firmware's rate limit: every torque the drive applies moves by
//    at most that per millisecond (the firmware's commands already do, to the wire's rounding),
//    so taking over for a quick stop, handing back, or restoring torque after a fault reset
//    ramps instead of stepping. Only its own command-timeout removal is a step (category 0).
struct DriveTuning {
  std::array<double, kNumJoints> kp_Nm_per_rad{};   // motor side: joint Kp / N²
  std::array<double, kNumJoints> kd_Nms_per_rad{};  // motor side: joint Kd / N²
  std::array<double, kNumJoints> rad_per_count{};   // motor encoder: 2π / counts per revolution
  std::array<double, kNumJoints> peak_Nm{};         // motor side
  std::array<double, kNumJoints> rate_Nm_per_ms{};  // motor side
  // Spring-applied holding brakes: milliseconds from "no torque wanted" to closed (small
  // servo-motor brakes close in 10–40 ms).
  std::uint32_t brake_engage_ms = 20;
  bool commissioned() const { return rad_per_count[0] > 0.0; }
};
// The firmware's gains placed at `pose` (control::place_gains) and its torque and rate limits,
// carried to the motor side: the drive holds as the firmware would, but on the encoder it sees.
DriveTuning commission_drive(const robot::Description& desc, const JointVec<double>& pose);

struct DriveNodeConfig {
  // SYNCs without a valid command before the drive removes torque (cat. 0 on the drive side).
  std::uint32_t command_timeout_syncs = 10;
  bool record_rows = true;  // keep the plant's half of each tick's log row
  // Map the torque-actual TPDO2 (0x281): sent right after each feedback (identification).
  bool send_torque_actual = false;
  // Not commissioned: the DriveNode commissions it from robot::nominal() at the centre of
  // Table 1 (commission_drive).
  DriveTuning tuning;
};

struct DriveNodeStats {
  std::uint32_t syncs = 0;
  std::uint32_t sync_gaps = 0;             // SYNC counter jumped (SYNCs lost on the way)
  std::uint32_t commands = 0;              // valid commands taken
  std::uint32_t stale_commands = 0;        // valid, but for an older SYNC (late)
  std::uint32_t held_ticks = 0;            // ticks advanced with the previous command (none came)
  std::uint32_t timeouts = 0;              // command timeouts (torque removed)
  std::uint32_t ignored = 0;               // protocol frames addressed to other nodes
  std::uint32_t send_failures = 0;         // feedback or EMCY not accepted by the port
  std::uint32_t quick_stops = 0;           // quick stops entered (controlword 0x0002)
  std::uint32_t quick_stop_ticks = 0;      // milliseconds run on the drive's own hold
  std::uint32_t quick_stop_saturated = 0;  // of those, ticks with an axis at its peak torque
  // Ticks the drive's slew limit cut a step (counted, never silent).
  std::uint32_t slew_limited = 0;
  std::uint32_t brake_engagements = 0;   // holding brakes closed (after having been enabled)
  std::uint32_t torque_frames = 0;       // torque-actual TPDO2 frames sent
  std::uint32_t torque_unencodable = 0;  // a measured torque outside the field: frame not sent
  can::RejectCounters rejects;           // refused frames by reason
  can::SeqTracker command_seq;           // loss / duplicates / reordering of the RPDO
  BusStateStats bus;                     // error frames and bus-state changes (EMCYs sent)
};

class DriveNode {
 public:
  DriveNode(hal::CanPort& port, DrivePlant& plant, const DriveNodeConfig& config = {});

  // Handles every frame pending on the port. Returns the number of frames handled.
  int service();
  // Handles one frame (tests, or a caller that reads the port itself).
  void handle(const can::Frame& f);

  bool stop_requested() const { return stop_requested_; }  // NMT stop received
  bool fault() const { return fault_; }
  bool quick_stop_active() const { return quick_stop_active_; }
  bool braked() const { return braked_; }
  // The motor torque the drive set for the last millisecond (command or its own hold).
  const JointVec<double>& applied_motor_torque_Nm() const { return applied_Nm_; }
  const DriveNodeStats& stats() const { return stats_; }
  hal::CanBusState bus_state() const { return bus_.state(); }
  const Log& rows() const { return rows_; }
  // Room for n rows before the run: no reallocation (a copy of megabytes) inside a real-time run.
  void reserve_rows(std::size_t n) { rows_.reserve(n); }

 private:
  void on_sync(const can::Sync& s);
  void on_command(const can::DriveCommand& c);
  void step_plant();
  JointVec<double> quick_stop_torque();
  JointVec<double> slew(const JointVec<double>& motor_Nm);
  void send_torque_actual(std::uint8_t sync_counter);
  void reject(const can::Frame& f, can::Reject r);
  std::uint16_t statusword() const;

  hal::CanPort& port_;
  DrivePlant& plant_;
  DriveNodeConfig config_;
  DriveNodeStats stats_;
  BusStateMonitor bus_;
  Log rows_;
  bool started_ = false;
  std::uint8_t sync_counter_ = 0;
  bool command_for_this_sync_ = false;
  can::DriveCommand last_command_;
  bool have_command_ = false;
  std::uint32_t missing_ = 0;
  bool fault_ = false;
  bool powered_ = false;  // operation was enabled at least once (brakes released)
  bool late_ = false;
  bool stop_requested_ = false;
  bool emcy_sent_this_sync_ = false;
  std::uint16_t tx_seq_ = 0;
  std::uint16_t torque_seq_ = 0;
  bool quick_stop_active_ = false;
  bool braked_ = false, slew_cut_ = false;
  std::uint32_t brake_delay_ms_ = 0;
  std::array<std::uint32_t, kNumJoints> qs_hold_counts_{}, qs_prev_counts_{};
  JointVec<double> applied_Nm_ = JointVec<double>::Zero();
};

// ---- Exact per-tick row files: every double as a C99 hex float, so a file read back gives
// the same bits (the two programs each write their half; merge_rows joins them). ----

enum class RowHalf : std::uint8_t { kController, kPlant };
bool write_rows_exact(const std::string& path, const Log& rows, RowHalf half);
bool read_rows_exact(const std::string& path, Log& rows, RowHalf half, std::string& error);
// Controller fields from `controller`, plant fields from `plant`; false when the counts differ.
bool merge_rows(const Log& controller, const Log& plant, Log& out, std::string& error);

}  // namespace ffdrive::sim
