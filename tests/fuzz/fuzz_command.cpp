// libFuzzer harness: the command parser — command frames (0x610) from an outside client, decoded
// (can::decode(Frame, Command)) and executed by the firmware session, interleaved with ticks on
// steady feedback so that enable, start, stop, clear-fault and set payload (FD 48 bytes, any
// scaled integers: the controller's validation answers) all become reachable. Invariants:
//   - a command frame that decodes re-encodes to the same bytes;
//   - a refused frame is never executed: no reply, state and queue unchanged;
//   - an executed command is answered by exactly one reply that echoes code and token, whose
//     result is the controller's refusal and whose state is the controller's state; an accepted
//     command moves the state machine exactly as control::transition says, a refused one
//     changes nothing.
#include "ffdrive/control/state_machine.hpp"
#include "fuzz_session_rig.hpp"

using namespace ffdrive;
using ffdrive::fuzz::Reader;

namespace {

constexpr int kMaxTicks = 64;

// The state-machine event of each command (kStatusRequest has none).
bool event_of(can::CommandCode c, control::Event& e) {
  switch (c) {
    case can::CommandCode::kEnable:
      e = control::Event::kCmdEnable;
      return true;
    case can::CommandCode::kDisable:
      e = control::Event::kCmdDisable;
      return true;
    case can::CommandCode::kStart:
      e = control::Event::kCmdStart;
      return true;
    case can::CommandCode::kStop:
      e = control::Event::kCmdStop;
      return true;
    case can::CommandCode::kSetMethod:
      e = control::Event::kCmdSetMethod;
      return true;
    case can::CommandCode::kClearFault:
      e = control::Event::kCmdClearFault;
      return true;
    case can::CommandCode::kSetPayload:
      e = control::Event::kCmdSetPayload;
      return true;
    case can::CommandCode::kStatusRequest:
      return false;
  }
  return false;
}

void command(fuzz::SessionRig& rig, const can::Frame& f) {
  auto& s = *rig.session;
  can::Command c;
  const can::Reject r = can::decode(f, c);
  const fuzz::Snapshot before = fuzz::Snapshot::of(s);
  const std::size_t sent = rig.port.sent.size();
  s.handle(f);
  std::size_t replies = 0;
  can::Reply reply;
  for (std::size_t i = sent; i < rig.port.sent.size(); ++i) {
    fuzz::SessionRig::check_outgoing(rig.port.sent[i]);
    if (rig.port.sent[i].id == can::kFwReplyId) {
      ++replies;
      FUZZ_CHECK(can::decode(rig.port.sent[i], reply) == can::Reject::kNone);
    }
  }
  if (r != can::Reject::kNone) {
    FUZZ_CHECK(replies == 0u);
    FUZZ_CHECK(fuzz::Snapshot::of(s) == before);
    return;
  }
  // Re-encodes to the same bytes (classic; the FD flag is the client's choice).
  can::Frame g;
  FUZZ_CHECK(can::encode(c, g) == can::Reject::kNone);
  FUZZ_CHECK(fuzz::same_frame(f, g, false));

  FUZZ_CHECK(replies == 1u);
  FUZZ_CHECK(reply.code == static_cast<std::uint8_t>(c.code) && reply.token == c.token);
  const auto& ctrl = s.controller();
  FUZZ_CHECK(reply.state == static_cast<std::uint8_t>(ctrl.state()));
  FUZZ_CHECK(reply.faults == static_cast<std::uint16_t>(ctrl.status().faults & 0xFFFFu));
  control::Event e;
  if (!event_of(c.code, e)) {
    FUZZ_CHECK(reply.result == can::kResultAccepted && ctrl.state() == before.state);
    return;
  }
  if (reply.result == can::kResultAccepted) {
    FUZZ_CHECK(control::transition(before.state, e).refusal == control::Refusal::kNone);
    FUZZ_CHECK(ctrl.state() == control::transition(before.state, e).next);
  } else {
    FUZZ_CHECK(reply.result == static_cast<std::uint8_t>(ctrl.status().last_refusal));
    FUZZ_CHECK(ctrl.state() == before.state);  // a refusal changes nothing
    FUZZ_CHECK(ctrl.status().faults == before.faults);
    FUZZ_CHECK(ctrl.status().refused_commands == before.refused + 1u);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  Reader in(data, size);
  fuzz::SessionRig rig(/*auto_enable=*/false);
  int ticks = 0;
  while (!in.empty() && ticks < kMaxTicks) {
    const std::uint8_t op = in.u8();
    if ((op & 0x80u) != 0u) {
      // (op & 0x7F) + 1 ticks on steady, fresh feedback (or none, bit 6: lost feedback).
      const int n = (op & 0x0F) + 1;
      for (int k = 0; k < n && ticks < kMaxTicks; ++k, ++ticks) {
        rig.begin();
        if ((op & 0x40u) == 0u)
          rig.session->handle(rig.feedback(rig.base_counts, rig.sync));
        rig.finish();
      }
      continue;
    }
    // A command frame: format from op, 8 payload bytes from the input; with bit 6 of op the
    // reserved bytes are forced to zero so that most frames get past the reserved-byte rule.
    can::Frame f;
    f.id = (op & 0x20u) != 0u ? can::kFwCommandId : fuzz::kIds[op % fuzz::kNumIds];
    f.fd = (op & 0x10u) != 0u;
    f.len = (op & 0x08u) != 0u ? static_cast<std::uint8_t>(in.u8() % 65u) : can::kCommandLen;
    for (std::size_t i = 0; i < f.len; ++i)
      f.data[i] = in.u8();
    if ((op & 0x40u) != 0u) {
      for (std::size_t i = 3; i < f.len; ++i)
        f.data[i] = 0;
      f.data[0] = static_cast<std::uint8_t>(f.data[0] % 9u);
      f.data[2] = static_cast<std::uint8_t>(f.data[2] % 4u);
    }
    if (f.id == can::kFwCommandId)
      command(rig, f);
    else
      rig.session->handle(f);
  }
  return 0;
}
