// libFuzzer harness: the firmware session's frame handling (FirmwareSession::handle, its single
// entry point for received frames) interleaved with control ticks, on made-up drive feedback:
// arbitrary frames, arbitrary encoder motion (glitches, wraps, huge jumps), lost, stale and
// duplicated feedback, commands in any order. Invariants:
//   - no torque command (the controller's, and target + offset on the wire) is non-finite,
//     above its limit or stepping more than the rate limit; every frame sent decodes;
//   - a frame the session refuses or ignores changes nothing (state, faults, queue, the tick's
//     feedback) and never becomes a setpoint.
#include "fuzz_session_rig.hpp"

using namespace ffdrive;
using ffdrive::fuzz::Reader;

namespace {

constexpr int kMaxTicks = 64;  // bounds the time per input (the tick is the costly part)

void handle_checked(fuzz::SessionRig& rig, const can::Frame& f) {
  auto& s = *rig.session;
  const fuzz::Snapshot before = fuzz::Snapshot::of(s);
  const std::uint32_t rejected = s.stats().rejects.total;
  const std::uint32_t ignored = s.stats().ignored;
  const std::uint32_t stale = s.stats().stale_feedback;
  const std::size_t sent = rig.port.sent.size();
  s.handle(f);
  for (std::size_t i = sent; i < rig.port.sent.size(); ++i)
    fuzz::SessionRig::check_outgoing(rig.port.sent[i]);
  const bool refused = s.stats().rejects.total != rejected;
  if (refused || s.stats().ignored != ignored) {
    FUZZ_CHECK(fuzz::Snapshot::of(s) == before);
    // At most an EMCY answers a refused frame; nothing answers an ignored one.
    FUZZ_CHECK(rig.port.sent.size() <= sent + (refused ? 1u : 0u));
    for (std::size_t i = sent; i < rig.port.sent.size(); ++i)
      FUZZ_CHECK(rig.port.sent[i].id == can::emcy_id(can::kFirmwareNode));
  }
  if (s.stats().stale_feedback != stale) {
    FUZZ_CHECK(fuzz::Snapshot::of(s) == before);  // stale or duplicate feedback is not fed
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Reader in(data, size);
  fuzz::SessionRig rig(/*auto_enable=*/(size & 1u) == 0u);
  std::array<std::uint32_t, kNumJoints> counts = rig.base_counts;
  int ticks = 0;
  while (!in.empty() && ticks < kMaxTicks) {
    const std::uint8_t op = in.u8();
    switch (op & 7u) {
      case 0:
      case 1:
      case 7: {  // a tick with its feedback, the encoders moved by op-chosen steps
        if ((op & 0x08u) != 0u) {
          const unsigned shift = (op >> 4) & 0x0Fu;
          for (auto& c : counts) {
            const auto step = static_cast<std::int8_t>(in.u8());
            c += static_cast<std::uint32_t>(static_cast<std::int32_t>(step) * (1 << shift));
          }
        }
        rig.begin();
        handle_checked(rig, rig.feedback(counts, rig.sync));
        rig.finish();
        ++ticks;
        break;
      }
      case 2:  // a tick whose feedback is lost
        rig.begin();
        rig.finish();
        ++ticks;
        break;
      case 3: {  // late (for the previous SYNC), duplicated, or both
        rig.begin();
        const std::uint8_t prev =
            rig.sync == 1u ? can::kSyncCounterMax : static_cast<std::uint8_t>(rig.sync - 1u);
        if ((op & 0x08u) != 0u)
          handle_checked(rig, rig.feedback(counts, prev));
        handle_checked(rig, rig.feedback(counts, rig.sync));
        if ((op & 0x10u) != 0u)
          handle_checked(rig, rig.feedback(counts, rig.sync));
        rig.finish();
        ++ticks;
        break;
      }
      case 4:  // any frame at all, between ticks
        handle_checked(rig, fuzz::read_frame(in));
        break;
      case 5: {  // a well-formed command with fuzzed code, token, argument
        can::Frame f;
        f.id = can::kFwCommandId;
        f.len = can::kCommandLen;
        f.fd = (op & 0x80u) != 0u;
        f.data[0] = static_cast<std::uint8_t>(in.u8() % 8u);
        f.data[1] = in.u8();
        f.data[2] = static_cast<std::uint8_t>(in.u8() % 4u);
        handle_checked(rig, f);
        break;
      }
      case 6: {  // this tick's feedback with one byte corrupted
        rig.begin();
        can::Frame f = rig.feedback(counts, rig.sync);
        const std::uint8_t at = static_cast<std::uint8_t>(in.u8() % 32u);
        f.data[at] = static_cast<std::uint8_t>(f.data[at] ^ in.u8());
        handle_checked(rig, f);
        rig.finish();
        ++ticks;
        break;
      }
      default:
        break;
    }
  }
  return 0;
}
