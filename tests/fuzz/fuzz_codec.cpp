// libFuzzer harness: every decoder of the frame codec (can/codec.hpp) on arbitrary frames.
// Invariants, per decoder and input:
//   - a decode that succeeds re-encodes to the very same frame (identifier, length, every byte;
//     the FD flag where the type requires FD), and every decoded field is inside its range;
//   - a refused frame leaves the output message exactly as it was (the sentinel survives);
//   - torque_to_uNm never lets NaN/Inf or a value beyond ±20 N·m through.
#include <cstring>

#include "ffdrive/can/codec.hpp"
#include "fuzz_common.hpp"

using namespace ffdrive;
using ffdrive::fuzz::Reader;

namespace {

// Sentinels: valid messages with unusual values, compared field by field after a refusal.
bool same(const can::Sync& a, const can::Sync& b) {
  return a.counter == b.counter;
}
bool same(const can::DriveFeedback& a, const can::DriveFeedback& b) {
  return a.seq == b.seq && a.sync_counter == b.sync_counter && a.statusword == b.statusword &&
         a.saturated_mask == b.saturated_mask && a.position_counts == b.position_counts;
}
bool same(const can::DriveTorque& a, const can::DriveTorque& b) {
  return a.seq == b.seq && a.sync_counter == b.sync_counter &&
         a.torque_actual_uNm == b.torque_actual_uNm;
}
bool same(const can::DriveCommand& a, const can::DriveCommand& b) {
  return a.seq == b.seq && a.sync_counter == b.sync_counter && a.controlword == b.controlword &&
         a.target_torque_uNm == b.target_torque_uNm && a.torque_offset_uNm == b.torque_offset_uNm;
}
bool same(const can::FwStatus& a, const can::FwStatus& b) {
  return a.seq == b.seq && a.state == b.state && a.method == b.method &&
         a.statusword == b.statusword && a.last_refusal == b.last_refusal &&
         a.saturated_mask == b.saturated_mask && a.faults == b.faults && a.tick == b.tick &&
         a.bad_frames == b.bad_frames && a.deadline_misses == b.deadline_misses;
}
bool same(const can::Command& a, const can::Command& b) {
  return a.code == b.code && a.token == b.token && a.argument == b.argument &&
         a.payload.mass_g == b.payload.mass_g && a.payload.com_0p1mm == b.payload.com_0p1mm &&
         a.payload.inertia_1e6kgm2 == b.payload.inertia_1e6kgm2;
}
bool same(const can::Reply& a, const can::Reply& b) {
  return a.code == b.code && a.token == b.token && a.result == b.result && a.state == b.state &&
         a.statusword == b.statusword && a.faults == b.faults;
}
bool same(const can::Emcy& a, const can::Emcy& b) {
  return a.error_code == b.error_code && a.error_register == b.error_register &&
         a.reason == b.reason && a.frame_id == b.frame_id && a.count == b.count;
}
bool same(const can::Heartbeat& a, const can::Heartbeat& b) {
  return a.state == b.state;
}
bool same(const can::Nmt& a, const can::Nmt& b) {
  return a.command == b.command && a.node == b.node;
}

// Field ranges a decoded message must respect (what the decoder promises its callers).
bool in_range(const can::Sync& m) {
  return m.counter >= 1u && m.counter <= can::kSyncCounterMax;
}
bool in_range(const can::DriveFeedback& m) {
  return m.sync_counter >= 1u && m.sync_counter <= can::kSyncCounterMax &&
         (m.saturated_mask & 0xC0u) == 0u;
}
bool in_range(const can::DriveTorque& m) {
  if (m.sync_counter < 1u || m.sync_counter > can::kSyncCounterMax)
    return false;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    if (!can::torque_in_range(m.torque_actual_uNm[j]))
      return false;
  }
  return true;
}
bool in_range(const can::DriveCommand& m) {
  if (m.sync_counter < 1u || m.sync_counter > can::kSyncCounterMax ||
      !can::controlword_defined(m.controlword))
    return false;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    if (!can::torque_in_range(m.target_torque_uNm[j]) ||
        !can::torque_in_range(m.torque_offset_uNm[j]))
      return false;
  }
  return true;
}
bool in_range(const can::FwStatus& m) {
  return m.state <= can::kMaxStateCode && m.method <= can::kMaxMethodCode &&
         m.last_refusal <= can::kMaxRefusalCode && (m.saturated_mask & 0xC0u) == 0u &&
         (m.faults & ~can::kFaultBitsMask) == 0u;
}
bool in_range(const can::Command& m) {
  return can::check_command(static_cast<std::uint8_t>(m.code), m.argument) == can::Reject::kNone;
}
bool in_range(const can::Reply& m) {
  return can::command_defined(m.code) && m.result <= can::kMaxRefusalCode &&
         m.state <= can::kMaxStateCode;
}
bool in_range(const can::Emcy& m) {
  return m.reason < can::kNumRejects;
}
bool in_range(const can::Heartbeat& m) {
  return can::heartbeat_state_defined(m.state);
}
bool in_range(const can::Nmt& m) {
  return can::nmt_defined(m.command) && m.node <= 0x7Fu;
}

template <typename M>
M sentinel();
template <>
can::Sync sentinel() {
  return can::Sync{77};
}
template <>
can::DriveFeedback sentinel() {
  can::DriveFeedback m;
  m.seq = 0xBEEF;
  m.sync_counter = 13;
  m.statusword = 0x1234;
  m.saturated_mask = 0x15;
  m.position_counts = {1, 22, 333, 4444, 55555, 666666};
  return m;
}
template <>
can::DriveTorque sentinel() {
  can::DriveTorque m;
  m.seq = 0xD00D;
  m.sync_counter = 42;
  m.torque_actual_uNm = {-6, 5, -4, 3, -2, 1};
  return m;
}
template <>
can::DriveCommand sentinel() {
  can::DriveCommand m;
  m.seq = 0xCAFE;
  m.sync_counter = 99;
  m.controlword = can::kCwSwitchOn;
  m.target_torque_uNm = {-1, 2, -3, 4, -5, 6};
  m.torque_offset_uNm = {7, -8, 9, -10, 11, -12};
  return m;
}
template <>
can::FwStatus sentinel() {
  can::FwStatus m;
  m.seq = 4321;
  m.state = 3;
  m.method = 1;
  m.statusword = 0x0F0F;
  m.last_refusal = 2;
  m.saturated_mask = 0x21;
  m.faults = 0x81;
  m.tick = 123456789;
  m.bad_frames = 17;
  m.deadline_misses = 3;
  return m;
}
template <>
can::Command sentinel() {
  can::Command m;
  m.code = can::CommandCode::kSetMethod;
  m.token = 0xA5;
  m.argument = 2;
  m.payload.mass_g = 77;
  m.payload.com_0p1mm = {1, -2, 3};
  m.payload.inertia_1e6kgm2 = {4, 5, 6, -7, 8, -9};
  return m;
}
template <>
can::Reply sentinel() {
  can::Reply m;
  m.code = 5;
  m.token = 0x5A;
  m.result = 4;
  m.state = 5;
  m.statusword = 0xABCD;
  m.faults = 0x0102;
  return m;
}
template <>
can::Emcy sentinel() {
  can::Emcy m;
  m.error_code = 0x8130;
  m.error_register = 0x11;
  m.reason = 3;
  m.frame_id = 0x181;
  m.count = 9;
  return m;
}
template <>
can::Heartbeat sentinel() {
  return can::Heartbeat{can::kHbStopped};
}
template <>
can::Nmt sentinel() {
  return can::Nmt{can::kNmtPreOperational, 0x10};
}

// Whether a decoded message must travel as CAN FD beyond what its type says (set payload).
template <typename M>
bool needs_fd(const M&) {
  return false;
}
bool needs_fd(const can::Command& m) {
  return m.code == can::CommandCode::kSetPayload;
}

// One decoder of a node-less message type against the frame.
template <typename M>
void check_decoder(const can::Frame& f, bool type_requires_fd) {
  M m = sentinel<M>();
  const can::Reject r = can::decode(f, m);
  if (r != can::Reject::kNone) {
    FUZZ_CHECK(same(m, sentinel<M>()));  // a refused frame changes nothing
    return;
  }
  FUZZ_CHECK(in_range(m));
  const bool requires_fd = type_requires_fd || needs_fd(m);
  can::Frame g;
  FUZZ_CHECK(can::encode(m, g) == can::Reject::kNone);
  FUZZ_CHECK(fuzz::same_frame(f, g, requires_fd));
  FUZZ_CHECK(g.fd == requires_fd);
}

// EMCY and heartbeat carry the node in their identifier.
template <typename M>
void check_node_decoder(const can::Frame& f, std::uint8_t node) {
  M m = sentinel<M>();
  const can::Reject r = can::decode(f, node, m);
  if (r != can::Reject::kNone) {
    FUZZ_CHECK(same(m, sentinel<M>()));
    return;
  }
  FUZZ_CHECK(in_range(m));
  can::Frame g;
  FUZZ_CHECK(can::encode(node, m, g) == can::Reject::kNone);
  FUZZ_CHECK(fuzz::same_frame(f, g, false));
}

// torque_to_uNm on arbitrary bit patterns (NaN payloads, ±Inf, denormals, huge values).
void check_torque(std::uint32_t f_bits, std::uint64_t d_bits) {
  float tf;
  double td;
  std::memcpy(&tf, &f_bits, sizeof tf);
  std::memcpy(&td, &d_bits, sizeof td);
  std::int32_t out = 0x7EADBEEF;
  const can::Reject rf = can::torque_to_uNm(tf, out);
  if (rf == can::Reject::kNone) {
    FUZZ_CHECK(std::isfinite(tf) && can::torque_in_range(out));
    FUZZ_CHECK(std::fabs(static_cast<double>(tf) * 1e6 - out) <= 0.5 + 1e-9 * std::fabs(out));
  } else {
    FUZZ_CHECK(out == 0x7EADBEEF);
    FUZZ_CHECK(std::isnan(tf) ? rf == can::Reject::kNonFinite : true);
  }
  out = 0x7EADBEEF;
  const can::Reject rd = can::torque_to_uNm(td, out);
  if (rd == can::Reject::kNone) {
    FUZZ_CHECK(std::isfinite(td) && can::torque_in_range(out));
    FUZZ_CHECK(std::fabs(td * 1e6 - out) <= 0.5 + 1e-9 * std::fabs(out));
  } else {
    FUZZ_CHECK(out == 0x7EADBEEF);
    FUZZ_CHECK(std::isnan(td) || std::isinf(td) ? rd == can::Reject::kNonFinite : true);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Reader in(data, size);
  // Several frames per input: each one through every decoder, whatever its identifier.
  for (int k = 0; k < 8 && !in.empty(); ++k) {
    const can::Frame f = fuzz::read_frame(in);
    check_decoder<can::Sync>(f, false);
    check_decoder<can::DriveFeedback>(f, true);
    check_decoder<can::DriveTorque>(f, true);
    check_decoder<can::DriveCommand>(f, true);
    check_decoder<can::FwStatus>(f, true);
    check_decoder<can::Command>(f, false);
    check_decoder<can::Reply>(f, false);
    check_decoder<can::Nmt>(f, false);
    for (std::uint8_t node : {can::kDriveNode, can::kFirmwareNode}) {
      check_node_decoder<can::Emcy>(f, node);
      check_node_decoder<can::Heartbeat>(f, node);
    }
  }
  if (in.left() >= 12) {
    const std::uint32_t fb = in.u32();
    const std::uint64_t db = in.u32() | (static_cast<std::uint64_t>(in.u32()) << 32);
    check_torque(fb, db);
  }
  // Sequence counters: the classification is consistent with the modulo-2^16 distance.
  can::SeqTracker seq;
  std::uint32_t events = 0;
  while (in.left() >= 2) {
    const std::uint16_t prev = seq.last;
    const bool seen = seq.seen;
    const std::uint16_t s = in.u16();
    const can::SeqEvent e = seq.observe(s);
    ++events;
    const auto ahead = static_cast<std::uint16_t>(s - prev);
    switch (e) {
      case can::SeqEvent::kFirst:
        FUZZ_CHECK(!seen && seq.last == s);
        break;
      case can::SeqEvent::kInOrder:
        FUZZ_CHECK(seen && ahead == 1u && seq.last == s);
        break;
      case can::SeqEvent::kGap:
        FUZZ_CHECK(seen && ahead > 1u && ahead < 0x8000u && seq.last == s);
        break;
      case can::SeqEvent::kDuplicate:
        FUZZ_CHECK(seen && ahead == 0u && seq.last == prev);
        break;
      case can::SeqEvent::kOld:
        FUZZ_CHECK(seen && ahead >= 0x8000u && seq.last == prev);
        break;
    }
  }
  FUZZ_CHECK(seq.duplicates + seq.old <= events);
  return 0;
}
