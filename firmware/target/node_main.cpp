// CAN node image: the firmware's CAN node (firmware/include/ffdrive/node/, the code the host
// programs run as ffdrive-fw) built for the MCU through its composition root node::Firmware —
// Controller<float> on the M4F, Controller<Q16> on the M3 — and run in the 1 ms SysTick
// interrupt against a loopback port that plays the drive: every SYNC is answered with the
// feedback of an arm at rest, except for a gap that latches the watchdog. A client enables the
// controller, sends an unknown frame and, after the gap, clears the fault. The image checks the
// node's frames and events (fixed-size buffer, no heap: the image's no_heap test covers the
// node) and prints PASS or FAIL through semihosting.

#include <cstdint>
#include <new>

#include "ffdrive/can/codec.hpp"
#include "ffdrive/hal/hal.hpp"
#include "ffdrive/node/bus_state.hpp"
#include "ffdrive/node/events.hpp"
#include "ffdrive/node/firmware.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "mps2.hpp"
#include "target_hal.hpp"

#if defined(FFDRIVE_VARIANT_FIXED)
#include "ffdrive/variant.hpp"
using Scalar = ffdrive::M3Scalar;
#else
using Scalar = float;
#endif

namespace {

using namespace ffdrive;

constexpr std::uint32_t kTicks = 200;
constexpr std::uint32_t kEnableTick = 3;        // the client's enable command
constexpr std::uint32_t kUnknownFrameTick = 5;  // a frame of nobody's (refused, one EMCY)
constexpr std::uint32_t kGapFirst = 100;        // the drive stays silent from here ...
constexpr std::uint32_t kGapTicks = 30;         // ... for longer than the watchdog's 20 ticks
constexpr std::uint32_t kClearTick = 160;       // the client's clear-fault command

// The drive (and a client) on the other end of the port: a fixed ring of frames to receive,
// and a tally of what the node sent.
class LoopbackBus final : public hal::CanPort {
 public:
  static constexpr std::size_t kQueueFrames = 8;

  hal::CanStatus send(const hal::CanFrame& h) override {
    const can::Frame f = node::from_hal(h);
    switch (f.id) {
      case can::kSyncId: {
        can::Sync s;
        if (can::decode(f, s) == can::Reject::kNone && answering)
          answer(s.counter);
        break;
      }
      case can::kDriveCommandId: {
        can::DriveCommand c;
        if (can::decode(f, c) == can::Reject::kNone) {
          ++commands;
          last_controlword = c.controlword;
        }
        break;
      }
      case can::kFwReplyId: {
        can::Reply r;
        if (can::decode(f, r) == can::Reject::kNone) {
          ++replies;
          refused_replies += r.result != 0u ? 1u : 0u;
        }
        break;
      }
      case can::kFwStatusId:
        ++status;
        break;
      case can::heartbeat_id(can::kFirmwareNode):
        ++heartbeats;
        break;
      case can::emcy_id(can::kFirmwareNode):
        ++emcys;
        break;
      default:
        ++other;
        break;
    }
    return hal::CanStatus::kOk;
  }

  hal::CanStatus receive(hal::CanFrame& h) override {
    if (size_ == 0)
      return hal::CanStatus::kWouldBlock;
    h = ring_[head_];
    head_ = (head_ + 1) % kQueueFrames;
    --size_;
    return hal::CanStatus::kOk;
  }

  void push(const can::Frame& f) {
    if (size_ == kQueueFrames) {
      ++overflows;
      return;
    }
    ring_[(head_ + size_) % kQueueFrames] = node::to_hal(f);
    ++size_;
  }

  void push_command(can::CommandCode code, std::uint8_t token) {
    can::Frame f;
    if (can::encode(can::Command{code, token, 0}, f) == can::Reject::kNone)
      push(f);
  }

  std::uint32_t counts[kNumJoints] = {};
  bool answering = true;
  std::uint32_t commands = 0, replies = 0, refused_replies = 0, status = 0, heartbeats = 0;
  std::uint32_t emcys = 0, other = 0, overflows = 0;
  std::uint16_t last_controlword = 0;

 private:
  void answer(std::uint8_t counter) {
    can::DriveFeedback fb;
    fb.seq = seq_++;
    fb.sync_counter = counter;
    fb.statusword = can::sw::kOperationEnabled;
    for (std::size_t j = 0; j < kNumJoints; ++j)
      fb.position_counts[j] = counts[j];
    can::Frame f;
    if (can::encode(fb, f) == can::Reject::kNone)
      push(f);
  }

  hal::CanFrame ring_[kQueueFrames] = {};
  std::size_t head_ = 0, size_ = 0;
  std::uint16_t seq_ = 0;
};

// Objects with virtual destructors are built in static storage in main, never as globals:
// a global's destructor would be registered with atexit, which pulls in the heap.
using Events = node::EventBuffer<16>;
alignas(LoopbackBus) unsigned char g_bus_storage[sizeof(LoopbackBus)];
alignas(Events) unsigned char g_events_storage[sizeof(Events)];
LoopbackBus* g_bus_ptr = nullptr;
Events* g_events_ptr = nullptr;
// The TickHal: of it the node's tick uses the SysTick cycle counter (the stage timers) only.
target::DriveRegisters g_regs;
target::TargetHal g_hal(g_regs);

// The whole firmware lives in .bss: no heap, nothing big on the stack.
alignas(node::Firmware<Scalar>) unsigned char g_fw_storage[sizeof(node::Firmware<Scalar>)];
node::Firmware<Scalar>* g_fw = nullptr;

volatile std::uint32_t g_tick = 0;
volatile bool g_done = false;

void print(const char* label, std::uint32_t v) {
  char line[96];
  char* p = line;
  for (const char* s = label; *s != '\0'; ++s)
    *p++ = *s;
  p = target::format_u32(p, v);
  *p++ = '\n';
  *p = '\0';
  target::semihost_write(line);
}

}  // namespace

// The 1 ms control interrupt: SYNC, the frames that came, the controller tick and its RPDO.
extern "C" void ISR_SysTick() {
  if (g_done || g_fw == nullptr || g_bus_ptr == nullptr)
    return;
  const std::uint32_t k = g_tick;
  LoopbackBus& bus = *g_bus_ptr;
  node::Node<Scalar>& n = g_fw->node();
  bus.answering = k < kGapFirst || k >= kGapFirst + kGapTicks;
  n.begin_tick(k);
  if (k == kEnableTick)
    bus.push_command(can::CommandCode::kEnable, 0x11);
  if (k == kUnknownFrameTick) {
    can::Frame f;
    f.id = 0x123;
    f.len = 1;
    bus.push(f);
  }
  if (k == kClearTick)
    bus.push_command(can::CommandCode::kClearFault, 0x22);
  n.drain();
  n.finish_tick(g_hal);
  if (k + 1u >= kTicks)
    g_done = true;
  g_tick = k + 1u;
}

int main() {
  using namespace ffdrive::target;
#if defined(FFDRIVE_VARIANT_FIXED)
  semihost_write("ffdrive node image: node::Firmware<Q16> (Q15.16)\n");
#else
  semihost_write("ffdrive node image: node::Firmware<float>\n");
#endif
  const robot::Description& desc = robot::nominal();
  // An arm at rest inside Table 1; the gains placed there, as the host programs do.
  const double pose_rad[kNumJoints] = {0.3, 0.4, 1.9, 0.2, -0.6, 0.5};
  node::ControllerSetup setup;
  setup.method = control::Method::kGravity;
  for (std::size_t j = 0; j < kNumJoints; ++j)
    setup.gain_pose_rad(static_cast<Eigen::Index>(j)) = pose_rad[j];
  node::NodeConfig nc;
  LoopbackBus& bus = *(g_bus_ptr = new (g_bus_storage) LoopbackBus());
  Events& events = *(g_events_ptr = new (g_events_storage) Events());
  g_fw =
      new (g_fw_storage) node::Firmware<Scalar>(bus, desc, robot::arm_parameters(desc), setup, nc);
  const auto& cfg = g_fw->controller().config();
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const double counts =
        pose_rad[j] / (2.0 * 3.14159265358979323846) * cfg.counts_per_joint_rev[j];
    bus.counts[j] = static_cast<std::uint32_t>(static_cast<std::int64_t>(counts + 0.5));
  }
  g_fw->node().set_event_sink(&events);
  g_fw->node().boot();

  systick_start(1000u);
  while (!g_done)
    wait_for_interrupt();
  systick_stop();

  const node::Node<Scalar>& n = g_fw->node();
  const node::NodeStats& st = n.stats();
  bool watchdog_latched = false, cleared = false, quick_stop = false, quick_stop_end = false;
  hal::Event e;
  std::uint32_t n_events = 0;
  while (events.pop(e)) {
    ++n_events;
    print("event code ", e.code);
    print("  at tick ", e.tick);
    switch (static_cast<node::EventCode>(e.code)) {
      case node::EventCode::kFaultLatched:
        watchdog_latched =
            watchdog_latched || e.args[0] == control::bits(control::Fault::kWatchdog);
        break;
      case node::EventCode::kFaultsCleared:
        cleared = true;
        break;
      case node::EventCode::kQuickStopBegin:
        quick_stop = true;
        break;
      case node::EventCode::kQuickStopEnd:
        quick_stop_end = true;
        break;
      case node::EventCode::kFaultTorqueOff:
      case node::EventCode::kBusState:
        break;
    }
  }
  print("ticks: ", st.ticks);
  print("command RPDOs: ", bus.commands);
  print("status TPDOs: ", bus.status);
  print("heartbeats: ", bus.heartbeats);
  print("replies: ", bus.replies);
  print("refused replies: ", bus.refused_replies);
  print("EMCYs: ", bus.emcys);
  print("frames rejected: ", st.rejects.total);
  print("feedback late: ", st.feedback_late);
  print("events: ", n_events);
  print("final state: ", static_cast<std::uint32_t>(g_fw->controller().state()));
  const bool ok = st.ticks == kTicks && bus.commands == kTicks &&
                  bus.status == kTicks / nc.status_period_ticks &&
                  bus.heartbeats == 1u + kTicks / nc.heartbeat_period_ticks && bus.replies == 2u &&
                  bus.refused_replies == 0u && st.rejects.total == 1u &&
                  st.feedback_late == kGapTicks && bus.overflows == 0u && bus.other == 0u &&
                  watchdog_latched && quick_stop && cleared && quick_stop_end &&
                  g_fw->controller().state() == control::State::kDisabled &&
                  bus.last_controlword == can::kCwShutdown;
  semihost_write(ok ? "PASS\n" : "FAIL\n");
  return ok ? 0 : 1;
}
