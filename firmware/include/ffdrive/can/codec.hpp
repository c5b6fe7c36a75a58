#pragma once
// Frame codec: pure functions between the messages of protocol.hpp and CAN frames. No
// allocation, no state. Every decoder checks identifier, format, length, every reserved byte and
// every field's range, and answers a Reject reason; a refused frame leaves the output untouched.
// Encoders refuse values they cannot represent (never a silent clamp); torques offered as
// floating point go through torque_to_uNm, which refuses NaN, ±Inf and out-of-range values.

#include <cstdint>

#include "ffdrive/can/protocol.hpp"
#include "ffdrive/robot/payload.hpp"

namespace ffdrive::can {

// ---- Little-endian field access ----

constexpr void put_u16(Frame& f, std::size_t at, std::uint16_t v) {
  f.data[at] = static_cast<std::uint8_t>(v & 0xFFu);
  f.data[at + 1] = static_cast<std::uint8_t>(v >> 8);
}
constexpr void put_u32(Frame& f, std::size_t at, std::uint32_t v) {
  for (std::size_t i = 0; i < 4; ++i)
    f.data[at + i] = static_cast<std::uint8_t>((v >> (8 * i)) & 0xFFu);
}
constexpr void put_i32(Frame& f, std::size_t at, std::int32_t v) {
  put_u32(f, at, static_cast<std::uint32_t>(v));  // two's complement, well defined since C++20
}
constexpr std::uint16_t get_u16(const Frame& f, std::size_t at) {
  return static_cast<std::uint16_t>(f.data[at] | (f.data[at + 1] << 8));
}
constexpr std::uint32_t get_u32(const Frame& f, std::size_t at) {
  std::uint32_t v = 0;
  for (std::size_t i = 0; i < 4; ++i)
    v |= static_cast<std::uint32_t>(f.data[at + i]) << (8 * i);
  return v;
}
constexpr std::int32_t get_i32(const Frame& f, std::size_t at) {
  return static_cast<std::int32_t>(get_u32(f, at));
}

constexpr bool zero_from(const Frame& f, std::size_t from, std::size_t to) {
  for (std::size_t i = from; i < to; ++i) {
    if (f.data[i] != 0u)
      return false;
  }
  return true;
}

// Starts a frame: identifier, format, length, all payload bytes zero.
constexpr void begin(Frame& f, std::uint32_t id, std::uint8_t len, bool fd) {
  f = Frame{};
  f.id = id;
  f.len = len;
  f.fd = fd;
}

// The common header checks: identifier, format, exact length.
constexpr Reject check_header(const Frame& f, std::uint32_t id, std::uint8_t len, bool need_fd) {
  if (f.id != id)
    return Reject::kUnknownId;
  if (need_fd && !f.fd)
    return Reject::kWrongFormat;
  if (f.len != len)
    return Reject::kWrongLength;
  return Reject::kNone;
}

// ---- Scaled torques ----

// N·m (any floating scalar) -> µN·m on the wire. Refuses NaN/±Inf (kNonFinite) and magnitudes
// above kMaxTorque_uNm (kTorqueOutOfRange); rounds to nearest.
template <typename S>
constexpr Reject torque_to_uNm(S torque_Nm, std::int32_t& out) {
  if (!(torque_Nm == torque_Nm))
    return Reject::kNonFinite;  // NaN
  const double x = static_cast<double>(torque_Nm) * 1e6;
  if (x > 1e300 || x < -1e300)
    return Reject::kNonFinite;  // ±Inf
  if (x > static_cast<double>(kMaxTorque_uNm) || x < -static_cast<double>(kMaxTorque_uNm))
    return Reject::kTorqueOutOfRange;
  out = static_cast<std::int32_t>(x >= 0.0 ? x + 0.5 : x - 0.5);
  return Reject::kNone;
}

template <typename S>
constexpr S uNm_to_Nm(std::int32_t v) {
  return static_cast<S>(static_cast<double>(v) * 1e-6);
}

// ---- SYNC (0x080, classic, 1 byte: counter 1..240) ----

constexpr Reject encode(const Sync& m, Frame& f) {
  if (m.counter == 0u || m.counter > kSyncCounterMax)
    return Reject::kBadCounter;
  begin(f, kSyncId, kSyncLen, false);
  f.data[0] = m.counter;
  return Reject::kNone;
}

constexpr Reject decode(const Frame& f, Sync& m) {
  if (const Reject r = check_header(f, kSyncId, kSyncLen, false); r != Reject::kNone)
    return r;
  if (f.data[0] == 0u || f.data[0] > kSyncCounterMax)
    return Reject::kBadCounter;
  m.counter = f.data[0];
  return Reject::kNone;
}

// ---- Drive feedback (0x181, FD 32) ----
//  0 u16 seq | 2 u8 sync_counter | 3 u8 reserved | 4 u16 statusword | 6 u8 saturated_mask |
//  7 u8 reserved | 8 + 4j u32 position_counts[j], j = 0..5

constexpr Reject encode(const DriveFeedback& m, Frame& f) {
  if (m.sync_counter == 0u || m.sync_counter > kSyncCounterMax)
    return Reject::kBadCounter;
  if ((m.saturated_mask & 0xC0u) != 0u)
    return Reject::kBadMask;
  begin(f, kDriveFeedbackId, kDriveFeedbackLen, true);
  put_u16(f, 0, m.seq);
  f.data[2] = m.sync_counter;
  put_u16(f, 4, m.statusword);
  f.data[6] = m.saturated_mask;
  for (std::size_t j = 0; j < kNumJoints; ++j)
    put_u32(f, 8 + 4 * j, m.position_counts[j]);
  return Reject::kNone;
}

constexpr Reject decode(const Frame& f, DriveFeedback& m) {
  if (const Reject r = check_header(f, kDriveFeedbackId, kDriveFeedbackLen, true);
      r != Reject::kNone)
    return r;
  if (f.data[3] != 0u || f.data[7] != 0u)
    return Reject::kReservedNonZero;
  if (f.data[2] == 0u || f.data[2] > kSyncCounterMax)
    return Reject::kBadCounter;
  if ((f.data[6] & 0xC0u) != 0u)
    return Reject::kBadMask;
  DriveFeedback out;
  out.seq = get_u16(f, 0);
  out.sync_counter = f.data[2];
  out.statusword = get_u16(f, 4);
  out.saturated_mask = f.data[6];
  for (std::size_t j = 0; j < kNumJoints; ++j)
    out.position_counts[j] = get_u32(f, 8 + 4 * j);
  m = out;
  return Reject::kNone;
}

// ---- Drive command (0x201, FD 64) ----
//  0 u16 seq | 2 u8 sync_counter | 3 u8 reserved | 4 u16 controlword | 6 u16 reserved |
//  8 + 4j i32 target_torque_uNm[j] | 32 + 4j i32 torque_offset_uNm[j] | 56..63 zero padding

constexpr bool torque_in_range(std::int32_t v) {
  return v <= kMaxTorque_uNm && v >= -kMaxTorque_uNm;
}

constexpr Reject encode(const DriveCommand& m, Frame& f) {
  if (m.sync_counter == 0u || m.sync_counter > kSyncCounterMax)
    return Reject::kBadCounter;
  if (!controlword_defined(m.controlword))
    return Reject::kBadControlword;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    if (!torque_in_range(m.target_torque_uNm[j]) || !torque_in_range(m.torque_offset_uNm[j]))
      return Reject::kTorqueOutOfRange;
  }
  begin(f, kDriveCommandId, kDriveCommandLen, true);
  put_u16(f, 0, m.seq);
  f.data[2] = m.sync_counter;
  put_u16(f, 4, m.controlword);
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    put_i32(f, 8 + 4 * j, m.target_torque_uNm[j]);
    put_i32(f, 32 + 4 * j, m.torque_offset_uNm[j]);
  }
  return Reject::kNone;
}

constexpr Reject decode(const Frame& f, DriveCommand& m) {
  if (const Reject r = check_header(f, kDriveCommandId, kDriveCommandLen, true); r != Reject::kNone)
    return r;
  if (f.data[3] != 0u || f.data[6] != 0u || f.data[7] != 0u || !zero_from(f, 56, 64))
    return Reject::kReservedNonZero;
  if (f.data[2] == 0u || f.data[2] > kSyncCounterMax)
    return Reject::kBadCounter;
  DriveCommand out;
  out.seq = get_u16(f, 0);
  out.sync_counter = f.data[2];
  out.controlword = get_u16(f, 4);
  if (!controlword_defined(out.controlword))
    return Reject::kBadControlword;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    out.target_torque_uNm[j] = get_i32(f, 8 + 4 * j);
    out.torque_offset_uNm[j] = get_i32(f, 32 + 4 * j);
    if (!torque_in_range(out.target_torque_uNm[j]) || !torque_in_range(out.torque_offset_uNm[j]))
      return Reject::kTorqueOutOfRange;
  }
  m = out;
  return Reject::kNone;
}

// ---- Drive torque actual (0x281, FD 32) ----
//  0 u16 seq | 2 u8 sync_counter | 3 u8 reserved | 4 + 4j i32 torque_actual_uNm[j] |
//  28..31 zero padding

constexpr Reject encode(const DriveTorque& m, Frame& f) {
  if (m.sync_counter == 0u || m.sync_counter > kSyncCounterMax)
    return Reject::kBadCounter;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    if (!torque_in_range(m.torque_actual_uNm[j]))
      return Reject::kTorqueOutOfRange;
  }
  begin(f, kDriveTorqueId, kDriveTorqueLen, true);
  put_u16(f, 0, m.seq);
  f.data[2] = m.sync_counter;
  for (std::size_t j = 0; j < kNumJoints; ++j)
    put_i32(f, 4 + 4 * j, m.torque_actual_uNm[j]);
  return Reject::kNone;
}

constexpr Reject decode(const Frame& f, DriveTorque& m) {
  if (const Reject r = check_header(f, kDriveTorqueId, kDriveTorqueLen, true); r != Reject::kNone)
    return r;
  if (f.data[3] != 0u || !zero_from(f, 28, 32))
    return Reject::kReservedNonZero;
  if (f.data[2] == 0u || f.data[2] > kSyncCounterMax)
    return Reject::kBadCounter;
  DriveTorque out;
  out.seq = get_u16(f, 0);
  out.sync_counter = f.data[2];
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    out.torque_actual_uNm[j] = get_i32(f, 4 + 4 * j);
    if (!torque_in_range(out.torque_actual_uNm[j]))
      return Reject::kTorqueOutOfRange;
  }
  m = out;
  return Reject::kNone;
}

// ---- Firmware status (0x190, FD 20) ----
//  0 u16 seq | 2 u8 state | 3 u8 method | 4 u16 statusword | 6 u8 last_refusal |
//  7 u8 saturated_mask | 8 u32 faults | 12 u32 tick | 16 u16 bad_frames | 18 u16 deadline_misses

inline constexpr std::uint8_t kMaxStateCode = 5;         // control::State::kFault
inline constexpr std::uint8_t kMaxMethodCode = 2;        // control::Method::kComplete
inline constexpr std::uint8_t kMaxRefusalCode = 15;      // control::Refusal::kGainBelowMinimum
inline constexpr std::uint32_t kFaultBitsMask = 0x3FFu;  // control::Fault bits 0..9

constexpr Reject check_status_fields(std::uint8_t state, std::uint8_t method, std::uint8_t refusal,
                                     std::uint8_t mask, std::uint32_t faults) {
  if (state > kMaxStateCode || method > kMaxMethodCode || refusal > kMaxRefusalCode)
    return Reject::kBadArgument;
  if ((mask & 0xC0u) != 0u)
    return Reject::kBadMask;
  if ((faults & ~kFaultBitsMask) != 0u)
    return Reject::kReservedNonZero;
  return Reject::kNone;
}

constexpr Reject encode(const FwStatus& m, Frame& f) {
  if (const Reject r =
          check_status_fields(m.state, m.method, m.last_refusal, m.saturated_mask, m.faults);
      r != Reject::kNone)
    return r;
  begin(f, kFwStatusId, kFwStatusLen, true);
  put_u16(f, 0, m.seq);
  f.data[2] = m.state;
  f.data[3] = m.method;
  put_u16(f, 4, m.statusword);
  f.data[6] = m.last_refusal;
  f.data[7] = m.saturated_mask;
  put_u32(f, 8, m.faults);
  put_u32(f, 12, m.tick);
  put_u16(f, 16, m.bad_frames);
  put_u16(f, 18, m.deadline_misses);
  return Reject::kNone;
}

constexpr Reject decode(const Frame& f, FwStatus& m) {
  if (const Reject r = check_header(f, kFwStatusId, kFwStatusLen, true); r != Reject::kNone)
    return r;
  FwStatus out;
  out.seq = get_u16(f, 0);
  out.state = f.data[2];
  out.method = f.data[3];
  out.statusword = get_u16(f, 4);
  out.last_refusal = f.data[6];
  out.saturated_mask = f.data[7];
  out.faults = get_u32(f, 8);
  out.tick = get_u32(f, 12);
  out.bad_frames = get_u16(f, 16);
  out.deadline_misses = get_u16(f, 18);
  if (const Reject r = check_status_fields(out.state, out.method, out.last_refusal,
                                           out.saturated_mask, out.faults);
      r != Reject::kNone)
    return r;
  m = out;
  return Reject::kNone;
}

// ---- Command (0x610, 8 bytes, classic or FD) ----
//  0 u8 code | 1 u8 token | 2 u8 argument | 3..7 reserved zero
// ---- Set payload (0x610 code 0x08, FD 48) ----
//  0 u8 code 0x08 | 1 u8 token | 2 u8 argument 0 | 3 u8 reserved | 4 u32 mass_g |
//  8 + 4k i32 com_0p1mm[k], k = 0..2 | 20 + 4k i32 inertia_1e6kgm2[k], k = 0..5 (Ixx Iyy Izz
//  Ixy Ixz Iyz) | 44..47 zero padding

constexpr Reject check_command(std::uint8_t code, std::uint8_t argument) {
  if (!command_defined(code))
    return Reject::kUnknownCommand;
  if (code == static_cast<std::uint8_t>(CommandCode::kSetMethod)) {
    if (argument > kMaxMethodCode)
      return Reject::kBadArgument;
  } else if (argument != 0u) {
    return Reject::kBadArgument;
  }
  return Reject::kNone;
}

constexpr Reject encode(const Command& m, Frame& f) {
  if (const Reject r = check_command(static_cast<std::uint8_t>(m.code), m.argument);
      r != Reject::kNone)
    return r;
  if (m.code == CommandCode::kSetPayload) {
    begin(f, kFwCommandId, kSetPayloadLen, true);
    put_u32(f, 4, m.payload.mass_g);
    for (std::size_t k = 0; k < 3; ++k)
      put_i32(f, 8 + 4 * k, m.payload.com_0p1mm[k]);
    for (std::size_t k = 0; k < 6; ++k)
      put_i32(f, 20 + 4 * k, m.payload.inertia_1e6kgm2[k]);
  } else {
    begin(f, kFwCommandId, kCommandLen, false);
  }
  f.data[0] = static_cast<std::uint8_t>(m.code);
  f.data[1] = m.token;
  f.data[2] = m.argument;
  return Reject::kNone;
}

constexpr Reject decode(const Frame& f, Command& m) {
  // Set payload has its own length and needs FD; every other command is 8 bytes.
  const bool set_payload =
      f.id == kFwCommandId && f.data[0] == static_cast<std::uint8_t>(CommandCode::kSetPayload);
  if (const Reject r =
          check_header(f, kFwCommandId, set_payload ? kSetPayloadLen : kCommandLen, set_payload);
      r != Reject::kNone)
    return r;
  if (set_payload ? (f.data[3] != 0u || !zero_from(f, 44, 48)) : !zero_from(f, 3, 8))
    return Reject::kReservedNonZero;
  if (const Reject r = check_command(f.data[0], f.data[2]); r != Reject::kNone)
    return r;
  Command out;
  out.code = static_cast<CommandCode>(f.data[0]);
  out.token = f.data[1];
  out.argument = f.data[2];
  if (set_payload) {
    out.payload.mass_g = get_u32(f, 4);
    for (std::size_t k = 0; k < 3; ++k)
      out.payload.com_0p1mm[k] = get_i32(f, 8 + 4 * k);
    for (std::size_t k = 0; k < 6; ++k)
      out.payload.inertia_1e6kgm2[k] = get_i32(f, 20 + 4 * k);
  }
  m = out;
  return Reject::kNone;
}

// The wire's scaled integers as a payload (exact decimal scaling; the controller validates).
inline robot::Payload payload_from_wire(const PayloadWire& w) {
  robot::Payload p;
  p.mass_kg = static_cast<double>(w.mass_g) * 1e-3;
  for (Eigen::Index k = 0; k < 3; ++k)
    p.com_m(k) = static_cast<double>(w.com_0p1mm[static_cast<std::size_t>(k)]) * 1e-4;
  const auto& i = w.inertia_1e6kgm2;
  auto v = [&](std::size_t k) { return static_cast<double>(i[k]) * 1e-6; };
  p.inertia_com_kgm2 << v(0), v(3), v(4), v(3), v(1), v(5), v(4), v(5), v(2);
  return p;
}

namespace detail {

// Nearest integer of x / unit; refuses NaN/±Inf (kNonFinite) and values outside [lo, hi].
inline Reject scaled(double x, double unit, double lo, double hi, std::int64_t& out) {
  const double v = x / unit;
  if (!(v == v) || v > 1e300 || v < -1e300)
    return Reject::kNonFinite;
  const double r = v >= 0.0 ? v + 0.5 : v - 0.5;
  if (r > hi + 1.0 || r < lo - 1.0)
    return Reject::kBadArgument;
  const auto n = static_cast<std::int64_t>(r);
  if (static_cast<double>(n) > hi || static_cast<double>(n) < lo)
    return Reject::kBadArgument;
  out = n;
  return Reject::kNone;
}

}  // namespace detail

// A payload as the wire's scaled integers, rounded to nearest (a client's side). Refuses what
// the fields cannot hold: NaN/±Inf (kNonFinite), a negative mass or a value beyond the field
// (kBadArgument); whether the payload is valid is the controller's to say.
inline Reject payload_to_wire(const robot::Payload& p, PayloadWire& out) {
  PayloadWire w;
  std::int64_t n = 0;
  if (const Reject r = detail::scaled(p.mass_kg, 1e-3, 0.0, 4294967295.0, n); r != Reject::kNone)
    return r;
  w.mass_g = static_cast<std::uint32_t>(n);
  constexpr double kLo = -2147483648.0, kHi = 2147483647.0;
  for (Eigen::Index k = 0; k < 3; ++k) {
    if (const Reject r = detail::scaled(p.com_m(k), 1e-4, kLo, kHi, n); r != Reject::kNone)
      return r;
    w.com_0p1mm[static_cast<std::size_t>(k)] = static_cast<std::int32_t>(n);
  }
  const Mat3<double>& i = p.inertia_com_kgm2;
  const double entries[6] = {i(0, 0), i(1, 1), i(2, 2), i(0, 1), i(0, 2), i(1, 2)};
  for (std::size_t k = 0; k < 6; ++k) {
    if (const Reject r = detail::scaled(entries[k], 1e-6, kLo, kHi, n); r != Reject::kNone)
      return r;
    w.inertia_1e6kgm2[k] = static_cast<std::int32_t>(n);
  }
  out = w;
  return Reject::kNone;
}

// ---- Reply (0x590, classic 8) ----
//  0 u8 code | 1 u8 token | 2 u8 result | 3 u8 state | 4 u16 statusword | 6 u16 faults

constexpr Reject encode(const Reply& m, Frame& f) {
  if (!command_defined(m.code))
    return Reject::kUnknownCommand;
  if (m.result > kMaxRefusalCode || m.state > kMaxStateCode)
    return Reject::kBadArgument;
  begin(f, kFwReplyId, kReplyLen, false);
  f.data[0] = m.code;
  f.data[1] = m.token;
  f.data[2] = m.result;
  f.data[3] = m.state;
  put_u16(f, 4, m.statusword);
  put_u16(f, 6, m.faults);
  return Reject::kNone;
}

constexpr Reject decode(const Frame& f, Reply& m) {
  if (const Reject r = check_header(f, kFwReplyId, kReplyLen, false); r != Reject::kNone)
    return r;
  if (!command_defined(f.data[0]))
    return Reject::kUnknownCommand;
  if (f.data[2] > kMaxRefusalCode || f.data[3] > kMaxStateCode)
    return Reject::kBadArgument;
  m.code = f.data[0];
  m.token = f.data[1];
  m.result = f.data[2];
  m.state = f.data[3];
  m.statusword = get_u16(f, 4);
  m.faults = get_u16(f, 6);
  return Reject::kNone;
}

// ---- EMCY (0x080 + node, classic 8) ----
//  0 u16 error_code | 2 u8 error_register | 3 u8 reason | 4 u16 frame_id | 6 u16 count

// The EMCY a node sends when it refuses a frame (CiA 301 communication error; a wrong length is
// a PDO length error): the refused frame's id and reason, and how many it has refused so far.
constexpr Emcy rejection_emcy(const Frame& refused, Reject r, std::uint32_t refused_total) {
  Emcy e;
  e.error_code = r == Reject::kWrongLength ? kEmcyPdoLength : kEmcyCommunication;
  e.error_register = 0x11;  // generic + communication
  e.reason = static_cast<std::uint8_t>(r);
  e.frame_id = static_cast<std::uint16_t>(refused.id & 0xFFFFu);
  e.count = static_cast<std::uint16_t>(refused_total > 0xFFFFu ? 0xFFFFu : refused_total);
  return e;
}

constexpr Reject encode(std::uint8_t node, const Emcy& m, Frame& f) {
  if (node == 0u || node > 0x7Fu)
    return Reject::kUnknownId;
  if (m.reason >= kNumRejects)
    return Reject::kBadArgument;
  begin(f, emcy_id(node), kEmcyLen, false);
  put_u16(f, 0, m.error_code);
  f.data[2] = m.error_register;
  f.data[3] = m.reason;
  put_u16(f, 4, m.frame_id);
  put_u16(f, 6, m.count);
  return Reject::kNone;
}

constexpr Reject decode(const Frame& f, std::uint8_t node, Emcy& m) {
  if (const Reject r = check_header(f, emcy_id(node), kEmcyLen, false); r != Reject::kNone)
    return r;
  if (f.data[3] >= kNumRejects)
    return Reject::kBadArgument;
  m.error_code = get_u16(f, 0);
  m.error_register = f.data[2];
  m.reason = f.data[3];
  m.frame_id = get_u16(f, 4);
  m.count = get_u16(f, 6);
  return Reject::kNone;
}

// ---- Heartbeat (0x700 + node, classic 1) ----

constexpr bool heartbeat_state_defined(std::uint8_t s) {
  return s == kHbBootUp || s == kHbStopped || s == kHbOperational || s == kHbPreOperational;
}

constexpr Reject encode(std::uint8_t node, const Heartbeat& m, Frame& f) {
  if (node == 0u || node > 0x7Fu)
    return Reject::kUnknownId;
  if (!heartbeat_state_defined(m.state))
    return Reject::kBadArgument;
  begin(f, heartbeat_id(node), kHeartbeatLen, false);
  f.data[0] = m.state;
  return Reject::kNone;
}

constexpr Reject decode(const Frame& f, std::uint8_t node, Heartbeat& m) {
  if (const Reject r = check_header(f, heartbeat_id(node), kHeartbeatLen, false);
      r != Reject::kNone)
    return r;
  if (!heartbeat_state_defined(f.data[0]))
    return Reject::kBadArgument;
  m.state = f.data[0];
  return Reject::kNone;
}

// ---- NMT (0x000, classic 2) ----
//  0 u8 command specifier | 1 u8 node (0 = all)

constexpr bool nmt_defined(std::uint8_t c) {
  return c == kNmtStart || c == kNmtStop || c == kNmtPreOperational;
}

constexpr Reject encode(const Nmt& m, Frame& f) {
  if (!nmt_defined(m.command))
    return Reject::kBadNmt;
  if (m.node > 0x7Fu)
    return Reject::kUnknownId;
  begin(f, kNmtId, kNmtLen, false);
  f.data[0] = m.command;
  f.data[1] = m.node;
  return Reject::kNone;
}

constexpr Reject decode(const Frame& f, Nmt& m) {
  if (const Reject r = check_header(f, kNmtId, kNmtLen, false); r != Reject::kNone)
    return r;
  if (!nmt_defined(f.data[0]))
    return Reject::kBadNmt;
  if (f.data[1] > 0x7Fu)
    return Reject::kUnknownId;
  m.command = f.data[0];
  m.node = f.data[1];
  return Reject::kNone;
}

// ---- Sequence counters on cyclic frames ----

enum class SeqEvent : std::uint8_t {
  kFirst,      // nothing seen before
  kInOrder,    // exactly the next one
  kGap,        // newer, with frames missing in between (lost)
  kDuplicate,  // the same counter again
  kOld,        // older than the last accepted one (late or reordered)
};

// Classifies 16-bit wrapping counters; `lost` counts the frames skipped by gaps.
struct SeqTracker {
  bool seen = false;
  std::uint16_t last = 0;
  std::uint32_t lost = 0, duplicates = 0, old = 0;

  SeqEvent observe(std::uint16_t s) {
    if (!seen) {
      seen = true;
      last = s;
      return SeqEvent::kFirst;
    }
    const auto ahead = static_cast<std::uint16_t>(s - last);  // modulo 2^16
    if (ahead == 0u) {
      ++duplicates;
      return SeqEvent::kDuplicate;
    }
    if (ahead >= 0x8000u) {
      ++old;
      return SeqEvent::kOld;
    }
    last = s;
    if (ahead == 1u)
      return SeqEvent::kInOrder;
    lost += static_cast<std::uint32_t>(ahead - 1u);
    return SeqEvent::kGap;
  }
};

}  // namespace ffdrive::can
