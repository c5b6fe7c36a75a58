#pragma once
// The ffdrive CAN protocol: identifiers, frame layouts and the words of the state machine
// (docs/protocol.md is the reference for every field; keep the two in step).
//
// CANopen-style (CiA 301/402): SYNC 0x080, EMCY 0x080+node, TPDO1 0x180+node, RPDO1 0x200+node,
// SDO-like command 0x600+node / reply 0x580+node, heartbeat 0x700+node, NMT 0x000. The six
// joint drives are one six-axis CiA 402 device (node 1, cyclic synchronous torque); the
// feedforward travels as the torque offset beside the feedback torque, so the drive (and a bus
// log) sees both. Every multi-byte field is little-endian; every physical value is a scaled
// integer whose unit is in its name.

#include <array>
#include <cstddef>
#include <cstdint>

#include "ffdrive/types.hpp"

namespace ffdrive::can {

// A CAN (FD) frame as the codec sees it: the same shape as hal::CanFrame, kept here so the
// core needs no HAL header.
struct Frame {
  std::uint32_t id = 0;  // 11-bit identifier
  std::uint8_t len = 0;  // payload bytes (0..64, a valid CAN FD length)
  bool fd = false;       // CAN FD frame (bit rate switched)
  std::array<std::uint8_t, 64> data{};
};

// ---- Nodes and identifiers ----

inline constexpr std::uint8_t kDriveNode = 0x01;     // the six-axis drive device (the plant)
inline constexpr std::uint8_t kFirmwareNode = 0x10;  // the controller: SYNC producer, NMT master

inline constexpr std::uint32_t kNmtId = 0x000;
inline constexpr std::uint32_t kSyncId = 0x080;
constexpr std::uint32_t emcy_id(std::uint8_t node) {
  return 0x080u + node;
}
constexpr std::uint32_t tpdo1_id(std::uint8_t node) {
  return 0x180u + node;
}
constexpr std::uint32_t tpdo2_id(std::uint8_t node) {
  return 0x280u + node;
}
constexpr std::uint32_t rpdo1_id(std::uint8_t node) {
  return 0x200u + node;
}
constexpr std::uint32_t sdo_tx_id(std::uint8_t node) {  // server -> client (reply)
  return 0x580u + node;
}
constexpr std::uint32_t sdo_rx_id(std::uint8_t node) {  // client -> server (command)
  return 0x600u + node;
}
constexpr std::uint32_t heartbeat_id(std::uint8_t node) {
  return 0x700u + node;
}

inline constexpr std::uint32_t kDriveFeedbackId = tpdo1_id(kDriveNode);  // 0x181
inline constexpr std::uint32_t kDriveTorqueId = tpdo2_id(kDriveNode);    // 0x281
inline constexpr std::uint32_t kDriveCommandId = rpdo1_id(kDriveNode);   // 0x201
inline constexpr std::uint32_t kFwStatusId = tpdo1_id(kFirmwareNode);    // 0x190
inline constexpr std::uint32_t kFwCommandId = sdo_rx_id(kFirmwareNode);  // 0x610
inline constexpr std::uint32_t kFwReplyId = sdo_tx_id(kFirmwareNode);    // 0x590

// ---- Payload lengths (bytes on the wire) ----

inline constexpr std::uint8_t kSyncLen = 1;            // classic
inline constexpr std::uint8_t kDriveFeedbackLen = 32;  // CAN FD
inline constexpr std::uint8_t kDriveTorqueLen = 32;    // CAN FD (28 used, 4 zero padding)
inline constexpr std::uint8_t kDriveCommandLen = 64;   // CAN FD (56 used, 8 zero padding)
inline constexpr std::uint8_t kFwStatusLen = 20;       // CAN FD
inline constexpr std::uint8_t kCommandLen = 8;         // classic or FD
inline constexpr std::uint8_t kSetPayloadLen = 48;     // CAN FD (44 used, 4 zero padding)
inline constexpr std::uint8_t kReplyLen = 8;           // classic
inline constexpr std::uint8_t kEmcyLen = 8;            // classic
inline constexpr std::uint8_t kHeartbeatLen = 1;       // classic
inline constexpr std::uint8_t kNmtLen = 2;             // classic

// ---- Value ranges ----

// SYNC counter per CiA 301: 1..240, then back to 1.
inline constexpr std::uint8_t kSyncCounterMax = 240;
constexpr std::uint8_t next_sync_counter(std::uint8_t c) {
  return c >= kSyncCounterMax ? std::uint8_t{1} : static_cast<std::uint8_t>(c + 1u);
}
// Torque fields: int32 in µN·m, motor side. ±20 N·m is far above any motor of this arm (peak
// ≤ 1.91 N·m, docs/robot-model.md §3) yet a value beyond it can only be a corrupt frame.
inline constexpr std::int32_t kMaxTorque_uNm = 20'000'000;

// ---- Why a frame was refused ----

enum class Reject : std::uint8_t {
  kNone,
  kUnknownId,         // no frame of this protocol has that identifier (for this receiver)
  kWrongLength,       // payload length differs from the documented one
  kWrongFormat,       // classic where FD is required (or FD with more than 8 bytes where
                      // classic is)
  kReservedNonZero,   // a reserved or padding byte is not 0
  kBadCounter,        // SYNC counter 0 or above 240
  kBadControlword,    // a controlword value the drive does not define
  kTorqueOutOfRange,  // |torque| above kMaxTorque_uNm
  kNonFinite,         // NaN or ±Inf offered for encoding (never reaches the wire)
  kBadMask,           // saturated mask with bits above joint 6
  kUnknownCommand,    // command code not in the table
  kBadArgument,       // command argument out of range (method > 2)
  kBadNmt,            // NMT command specifier unknown
};
inline constexpr int kNumRejects = 13;

constexpr const char* to_string(Reject r) {
  switch (r) {
    case Reject::kNone:
      return "ok";
    case Reject::kUnknownId:
      return "unknown id";
    case Reject::kWrongLength:
      return "wrong length";
    case Reject::kWrongFormat:
      return "wrong format (classic/FD)";
    case Reject::kReservedNonZero:
      return "reserved byte not zero";
    case Reject::kBadCounter:
      return "SYNC counter out of 1..240";
    case Reject::kBadControlword:
      return "undefined controlword";
    case Reject::kTorqueOutOfRange:
      return "torque out of range";
    case Reject::kNonFinite:
      return "non-finite value";
    case Reject::kBadMask:
      return "mask bit above joint 6";
    case Reject::kUnknownCommand:
      return "unknown command code";
    case Reject::kBadArgument:
      return "command argument out of range";
    case Reject::kBadNmt:
      return "unknown NMT command";
  }
  return "?";
}

// Counts every refused frame by reason (telemetry, EMCY). Counters saturate, never wrap.
struct RejectCounters {
  std::array<std::uint32_t, kNumRejects> by_reason{};
  std::uint32_t total = 0;

  void count(Reject r) {
    if (r == Reject::kNone)
      return;
    auto& c = by_reason[static_cast<std::size_t>(r)];
    if (c != UINT32_MAX)
      ++c;
    if (total != UINT32_MAX)
      ++total;
  }
};

// ---- CiA 402 controlword (drive RPDO) ----

inline constexpr std::uint16_t kCwDisableVoltage = 0x0000;  // power stage off
// Quick stop: the drive brakes and holds each axis on its own motor encoder (the firmware sends
// it while it is blind: feedback lost with the watchdog latched), the torque offset as hold.
inline constexpr std::uint16_t kCwQuickStop = 0x0002;
inline constexpr std::uint16_t kCwShutdown = 0x0006;         // ready, power stage off
inline constexpr std::uint16_t kCwSwitchOn = 0x0007;         // switched on, no torque yet
inline constexpr std::uint16_t kCwEnableOperation = 0x000F;  // torque applied
inline constexpr std::uint16_t kCwFaultReset = 0x0080;       // clears the drive's latched fault

constexpr bool controlword_defined(std::uint16_t cw) {
  return cw == kCwDisableVoltage || cw == kCwQuickStop || cw == kCwShutdown || cw == kCwSwitchOn ||
         cw == kCwEnableOperation || cw == kCwFaultReset;
}

// ---- Statusword bits (CiA 402 layout; bits 8, 12–15 manufacturer/mode specific) ----

namespace sw {
inline constexpr std::uint16_t kReadyToSwitchOn = 1u << 0;
inline constexpr std::uint16_t kSwitchedOn = 1u << 1;
inline constexpr std::uint16_t kOperationEnabled = 1u << 2;
inline constexpr std::uint16_t kFault = 1u << 3;
inline constexpr std::uint16_t kVoltageEnabled = 1u << 4;  // power stage on
inline constexpr std::uint16_t kQuickStopOff = 1u << 5;    // 0 while a stop ramp runs
inline constexpr std::uint16_t kSwitchOnDisabled = 1u << 6;
inline constexpr std::uint16_t kWarning = 1u << 7;  // saturation, late frames, CAN not active
inline constexpr std::uint16_t kRemote = 1u << 9;
inline constexpr std::uint16_t kTargetReached = 1u << 10;   // holding a point
inline constexpr std::uint16_t kInternalLimit = 1u << 11;   // a torque limit hit this tick
inline constexpr std::uint16_t kTracking = 1u << 12;        // following the queued path
inline constexpr std::uint16_t kFeedbackLate = 1u << 14;    // firmware: extrapolating feedback
inline constexpr std::uint16_t kCommandTimeout = 1u << 15;  // drive: RPDO timeout, torque off
}  // namespace sw

// ---- Commands to the firmware (0x610) and its replies (0x590) ----

enum class CommandCode : std::uint8_t {
  kEnable = 0x01,
  kDisable = 0x02,
  kStart = 0x03,
  kStop = 0x04,
  kSetMethod = 0x05,  // argument: 0 pd, 1 gravity, 2 complete
  kClearFault = 0x06,
  kStatusRequest = 0x07,
  kSetPayload = 0x08,  // FD 48 bytes: the payload as scaled integers (PayloadWire), argument 0
};

constexpr bool command_defined(std::uint8_t c) {
  return c >= 0x01 && c <= 0x08;
}

// Reply result byte: 0 accepted, 1..13 the controller's Refusal codes (control::Refusal).
inline constexpr std::uint8_t kResultAccepted = 0;

// Load data on the wire (set payload, 0x610 code 0x08): scaled integers in the link-6 frame,
// whose origin is the flange. Any value decodes; the controller validates the payload and
// answers a refusal in the reply (docs/protocol.md).
struct PayloadWire {
  std::uint32_t mass_g = 0;                       // 1 g
  std::array<std::int32_t, 3> com_0p1mm{};        // x, y, z in 0.1 mm
  std::array<std::int32_t, 6> inertia_1e6kgm2{};  // about the COM: Ixx Iyy Izz Ixy Ixz Iyz, 1e-6
};

// ---- NMT (0x000) ----

inline constexpr std::uint8_t kNmtStart = 0x01;
inline constexpr std::uint8_t kNmtStop = 0x02;  // the plant ends its run on this
inline constexpr std::uint8_t kNmtPreOperational = 0x80;

// Heartbeat states (CiA 301).
inline constexpr std::uint8_t kHbBootUp = 0x00;
inline constexpr std::uint8_t kHbStopped = 0x04;
inline constexpr std::uint8_t kHbOperational = 0x05;
inline constexpr std::uint8_t kHbPreOperational = 0x7F;

// ---- EMCY error codes (CiA 301 table) ----

inline constexpr std::uint16_t kEmcyNoError = 0x0000;
inline constexpr std::uint16_t kEmcyCommunication = 0x8100;    // a frame refused; bus warning
inline constexpr std::uint16_t kEmcyCanPassive = 0x8120;       // CAN controller error passive
inline constexpr std::uint16_t kEmcyLifeGuard = 0x8130;        // cyclic frame timeout
inline constexpr std::uint16_t kEmcyBusOffRecovered = 0x8140;  // back on the bus after bus-off
inline constexpr std::uint16_t kEmcyPdoLength = 0x8210;        // PDO of the wrong length
inline constexpr std::uint16_t kEmcyDeviceSpecific = 0xFF00;   // a controller fault latched

// ---- Decoded messages ----

struct Sync {
  std::uint8_t counter = 1;  // 1..240
};

// Drive -> firmware, answering each SYNC (TPDO1 of node 1, 0x181, FD 32 bytes).
struct DriveFeedback {
  std::uint16_t seq = 0;            // drive's own transmit counter, +1 per TPDO (wraps)
  std::uint8_t sync_counter = 0;    // the SYNC this answers
  std::uint16_t statusword = 0;     // sw:: bits
  std::uint8_t saturated_mask = 0;  // bit j: axis j's current loop saturated in the last tick
  std::array<std::uint32_t, kNumJoints> position_counts{};  // motor encoders, wrapping counters
};

// Drive -> firmware, right after the feedback of each SYNC, only while the drive maps it
// (identification runs; TPDO2 of node 1, 0x281, FD 32 bytes): the torque each current loop
// measured at the instant the encoders were latched (current × torque constant, CiA 402
// "torque actual value" 0x6077, here in µN·m).
struct DriveTorque {
  std::uint16_t seq = 0;          // drive's TPDO2 counter, +1 per frame (wraps)
  std::uint8_t sync_counter = 0;  // the SYNC this answers (as the feedback's)
  std::array<std::int32_t, kNumJoints> torque_actual_uNm{};  // motor side
};

// Firmware -> drive, once per SYNC (RPDO1 of node 1, 0x201, FD 64 bytes). The drive applies
// target + offset (cyclic synchronous torque, CiA 402 0x6071 + 0x60B2) while operation is
// enabled, zero torque otherwise. The split: offset = the feedforward of the method,
// target = the saturated command minus the offset (PD plus whatever the limit cut), so that
// target + offset is exactly the controller's saturated command.
struct DriveCommand {
  std::uint16_t seq = 0;          // firmware's transmit counter, +1 per RPDO (wraps)
  std::uint8_t sync_counter = 0;  // the SYNC whose feedback this command answers
  std::uint16_t controlword = kCwShutdown;
  std::array<std::int32_t, kNumJoints> target_torque_uNm{};  // motor side
  std::array<std::int32_t, kNumJoints> torque_offset_uNm{};  // motor side (feedforward)
};

// Firmware telemetry (TPDO1 of node 0x10, 0x190, FD 20 bytes), every 10th tick.
struct FwStatus {
  std::uint16_t seq = 0;
  std::uint8_t state = 0;   // control::State
  std::uint8_t method = 0;  // control::Method
  std::uint16_t statusword = 0;
  std::uint8_t last_refusal = 0;  // control::Refusal
  std::uint8_t saturated_mask = 0;
  std::uint32_t faults = 0;  // active control::Fault bits
  std::uint32_t tick = 0;
  std::uint16_t bad_frames = 0;       // refused frames since boot (saturating)
  std::uint16_t deadline_misses = 0;  // real-time ticks missed since boot (saturating)
};

// Client -> firmware (0x610, 8 bytes classic or FD; set payload: FD 48 bytes).
struct Command {
  CommandCode code = CommandCode::kStatusRequest;
  std::uint8_t token = 0;     // echoed in the reply, lets a client match answers
  std::uint8_t argument = 0;  // kSetMethod: method; others 0
  PayloadWire payload;        // kSetPayload only (zero otherwise)

  constexpr Command() = default;
  // {code, token, argument} as before the payload existed; the payload only where it is used.
  constexpr Command(CommandCode c, std::uint8_t t, std::uint8_t a, const PayloadWire& p = {})
      : code(c), token(t), argument(a), payload(p) {}
};

// Firmware -> client (0x590, 8 bytes classic).
struct Reply {
  std::uint8_t code = 0;  // the command code answered
  std::uint8_t token = 0;
  std::uint8_t result = 0;  // kResultAccepted or a control::Refusal
  std::uint8_t state = 0;   // control::State after the command
  std::uint16_t statusword = 0;
  std::uint16_t faults = 0;  // active control::Fault bits, low 16
};

// Either node -> everyone (0x080 + node, 8 bytes classic).
struct Emcy {
  std::uint16_t error_code = kEmcyNoError;
  std::uint8_t error_register = 0;  // CiA 301 0x1001: bit 0 generic, bit 4 communication
  std::uint8_t reason = 0;          // Reject of the refused frame (communication errors)
  std::uint16_t frame_id = 0;       // identifier of the refused frame, or the fault bits
  std::uint16_t count = 0;          // refused frames so far (saturating)
};

struct Heartbeat {
  std::uint8_t state = kHbOperational;
};

struct Nmt {
  std::uint8_t command = kNmtStart;
  std::uint8_t node = 0;  // 0: all nodes
};

}  // namespace ffdrive::can
