// The firmware's CAN node in the core (firmware/include/ffdrive/node/) on its own, without the
// host's session wrapper: the composition root node::Firmware over the in-memory bus with the
// drive node on a still arm, its event buffer, the event lines the host writes, the queue
// feeder, the statusword, and that a tick allocates nothing.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <string>
#include <vector>

#include "ffdrive/can/codec.hpp"
#include "ffdrive/hal/memory_bus.hpp"
#include "ffdrive/node/events.hpp"
#include "ffdrive/node/feeder.hpp"
#include "ffdrive/node/firmware.hpp"
#include "ffdrive/node/node.hpp"
#include "ffdrive/sim/can_nodes.hpp"
#include "ffdrive/sim/event_log.hpp"
#include "ffdrive/sim/rigid_plant.hpp"

// Every allocation of this program is counted: a window of ticks must count none. The
// replacements pair malloc with free; GCC, seeing both inlined, would call it a mismatch.
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
namespace {
std::atomic<std::uint64_t> g_allocations{0};
}  // namespace
void* operator new(std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n == 0 ? 1 : n))
    return p;
  throw std::bad_alloc();
}
void* operator new[](std::size_t n) {
  ++g_allocations;
  if (void* p = std::malloc(n == 0 ? 1 : n))
    return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept {
  std::free(p);
}
void operator delete[](void* p) noexcept {
  std::free(p);
}
void operator delete(void* p, std::size_t) noexcept {
  std::free(p);
}
void operator delete[](void* p, std::size_t) noexcept {
  std::free(p);
}

using namespace ffdrive;
using control::Fault;
using control::State;

namespace {

JointVec<double> pose() {
  JointVec<double> q;
  q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  return q;
}

class StillPlant final : public sim::DrivePlant {
 public:
  explicit StillPlant(const std::array<std::uint32_t, kNumJoints>& raw) : raw_(raw) {}
  void set_motor_torque(const JointVec<double>&) override {}
  void advance_1ms() override {}
  std::array<std::uint32_t, kNumJoints> encoders() const override { return raw_; }
  std::uint8_t saturated_mask() const override { return 0; }
  JointVec<double> motor_torque_actual_Nm() const override { return JointVec<double>::Zero(); }
  void record(sim::LogRow&) const override {}

 private:
  std::array<std::uint32_t, kNumJoints> raw_;
};

// Lockstep stage timers: a fixed budget per tick, not wall time.
struct Cycles {
  std::uint32_t cycles = 0;
  std::uint32_t cycle_count() { return cycles; }
};

struct CaptureLog final : hal::Log {
  std::vector<std::string> lines;
  void write(const char* line) override { lines.emplace_back(line); }
};

// node::Firmware and the drive node on the memory bus, a client port seeing every frame.
struct Rig {
  hal::MemoryBus bus;
  hal::CanPort* fw_port = bus.open();
  hal::CanPort* drive_port = bus.open();
  hal::MemoryBus::Port* client = bus.open();
  std::unique_ptr<StillPlant> plant;
  std::unique_ptr<sim::DriveNode> drive;
  std::unique_ptr<node::Firmware<float>> fw;
  node::EventBuffer<8> events;
  Cycles cycles;
  std::uint32_t tick = 0;

  Rig() {
    sim::RigidPlant counts(robot::nominal());
    counts.reset(pose());
    plant = std::make_unique<StillPlant>(counts.encoder_raw());
    sim::DriveNodeConfig dc;
    dc.record_rows = false;
    drive = std::make_unique<sim::DriveNode>(*drive_port, *plant, dc);
    node::ControllerSetup setup;
    setup.gain_pose_rad = pose();
    fw = std::make_unique<node::Firmware<float>>(*fw_port, robot::nominal(),
                                                 robot::arm_parameters(robot::nominal()), setup,
                                                 node::NodeConfig{});
    fw->node().set_event_sink(&events);
    fw->node().boot();
  }
  bool step() {
    node::Node<float>& n = fw->node();
    n.begin_tick(tick++);
    drive->service();
    n.drain();
    const bool got = n.feedback_ready();
    cycles.cycles += 1000;
    n.finish_tick(cycles);
    return got;
  }
  void command(can::CommandCode code, std::uint8_t token) {
    can::Frame f;
    ASSERT_EQ(can::encode(can::Command{code, token, 0}, f), can::Reject::kNone);
    ASSERT_EQ(client->send(sim::to_hal(f)), hal::CanStatus::kOk);
  }
  // The replies the client saw since the last call.
  std::vector<can::Reply> replies() {
    std::vector<can::Reply> out;
    hal::CanFrame h;
    while (client->receive(h) == hal::CanStatus::kOk) {
      can::Reply r;
      if (h.id == can::kFwReplyId && can::decode(sim::from_hal(h), r) == can::Reject::kNone)
        out.push_back(r);
    }
    return out;
  }
};

}  // namespace

// Boot to disabled on the first feedback, enable from the bus (one reply), hold; the drive's
// feedback lost for longer than the watchdog: kWatchdog latches with the quick stop handed to
// the drive; back, and a clear from the bus: disabled, the quick stop ends. Each step an event.
TEST(Node, RunsTheProtocolThroughItsCompositionRoot) {
  Rig rig;
  ASSERT_TRUE(rig.step());
  EXPECT_EQ(rig.fw->controller().state(), State::kDisabled);
  EXPECT_TRUE(rig.fw->node().drive_heard());
  rig.replies();
  rig.command(can::CommandCode::kEnable, 0x42);
  ASSERT_TRUE(rig.step());
  std::vector<can::Reply> r = rig.replies();
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].token, 0x42);
  EXPECT_EQ(r[0].result, 0u);
  EXPECT_EQ(rig.fw->controller().state(), State::kHolding);
  EXPECT_EQ(rig.fw->node().last_controlword(), can::kCwEnableOperation);
  for (int i = 0; i < 20; ++i)
    ASSERT_TRUE(rig.step());
  EXPECT_EQ(rig.events.size(), 0u);

  const std::uint32_t t_wd = rig.fw->controller().config().watchdog_ticks;
  rig.bus.drop_id(can::kDriveFeedbackId);
  for (std::uint32_t k = 0; k <= t_wd; ++k)
    EXPECT_FALSE(rig.step());
  EXPECT_EQ(rig.fw->controller().state(), State::kFault);
  EXPECT_TRUE(rig.fw->node().quick_stop());
  EXPECT_EQ(rig.fw->node().last_controlword(), can::kCwQuickStop);
  rig.bus.drop_id(0xFFFFFFFFu);
  for (int i = 0; i < 3; ++i)
    ASSERT_TRUE(rig.step());
  rig.replies();
  rig.command(can::CommandCode::kClearFault, 0x43);
  ASSERT_TRUE(rig.step());
  r = rig.replies();
  ASSERT_EQ(r.size(), 1u);
  EXPECT_EQ(r[0].result, 0u);
  EXPECT_EQ(rig.fw->controller().state(), State::kDisabled);
  EXPECT_EQ(rig.fw->node().last_controlword(), can::kCwShutdown);

  const std::uint32_t latch_tick = 22 + t_wd;  // 22 fresh ticks, then the (T_wd + 1)-th blind
  hal::Event e;
  ASSERT_TRUE(rig.events.pop(e));
  EXPECT_EQ(e.code, static_cast<std::uint16_t>(node::EventCode::kFaultLatched));
  EXPECT_EQ(e.tick, latch_tick);
  EXPECT_EQ(e.args[0], control::bits(Fault::kWatchdog));
  ASSERT_TRUE(rig.events.pop(e));
  EXPECT_EQ(e.code, static_cast<std::uint16_t>(node::EventCode::kQuickStopBegin));
  EXPECT_EQ(e.tick, latch_tick);
  ASSERT_TRUE(rig.events.pop(e));
  EXPECT_EQ(e.code, static_cast<std::uint16_t>(node::EventCode::kFaultsCleared));
  EXPECT_EQ(e.args[0], static_cast<std::uint32_t>(State::kDisabled));
  ASSERT_TRUE(rig.events.pop(e));
  EXPECT_EQ(e.code, static_cast<std::uint16_t>(node::EventCode::kQuickStopEnd));
  EXPECT_FALSE(rig.events.pop(e));
  EXPECT_EQ(rig.events.overwritten(), 0u);
  EXPECT_EQ(rig.fw->node().stats().ticks, rig.tick);
  EXPECT_EQ(rig.fw->node().stats().rejects.total, 0u);
}

// Holding, a tick of the node (SYNC, drain, controller tick, RPDO, status, heartbeat) allocates
// nothing.
TEST(Node, TicksWithoutAllocating) {
  Rig rig;
  ASSERT_TRUE(rig.step());
  rig.command(can::CommandCode::kEnable, 1);
  for (int i = 0; i < 10; ++i)
    ASSERT_TRUE(rig.step());
  ASSERT_EQ(rig.fw->controller().state(), State::kHolding);
  const std::uint64_t before = g_allocations.load();
  for (int i = 0; i < 300; ++i) {
    rig.command(can::CommandCode::kStatusRequest, static_cast<std::uint8_t>(i));
    rig.step();
    hal::CanFrame h;
    while (rig.client->receive(h) == hal::CanStatus::kOk) {
    }
  }
  EXPECT_EQ(g_allocations.load() - before, 0u);
  EXPECT_EQ(rig.fw->node().stats().commands, 301u);
}

// The host's text for each event: the lines the session's log has always had.
TEST(Node, EventLinesReadAsBefore) {
  CaptureLog log;
  sim::EventLines lines(&log);
  lines.post(node::make_event(node::EventCode::kFaultLatched, 41, control::bits(Fault::kWatchdog),
                              control::bits(Fault::kWatchdog)));
  lines.post(node::make_event(node::EventCode::kQuickStopBegin, 41));
  lines.post(node::make_event(node::EventCode::kFaultTorqueOff, 541, 0x4));
  lines.post(node::make_event(node::EventCode::kFaultsCleared, 600,
                              static_cast<std::uint32_t>(State::kDisabled)));
  lines.post(node::make_event(node::EventCode::kQuickStopEnd, 600));
  lines.post(node::make_event(node::EventCode::kBusState, 7,
                              static_cast<std::uint32_t>(hal::CanBusState::kErrorPassive)));
  hal::Event odd;
  odd.code = 99;
  odd.tick = 3;
  odd.args = {1, 2};
  lines.post(odd);
  const std::vector<std::string> want = {
      "tick 41: fault latched: watchdog (stop category 1), active faults 0x080",
      "tick 41: blind hold: quick stop handed to the drive (feedback missing)",
      "tick 541: fault reaction ends in torque off (cause persists: 0x004)",
      "tick 600: faults cleared (state disabled)",
      "tick 600: quick stop ended: the firmware's commands apply again",
      "tick 7: CAN bus state: error-passive",
      "tick 3: event 99 (1, 2)",
  };
  EXPECT_EQ(log.lines, want);
  sim::EventLines none;
  none.post(odd);  // no log: nothing, no crash
}

TEST(Node, EventBufferKeepsTheNewestAndCountsTheOverwritten) {
  node::EventBuffer<3> b;
  hal::Event e;
  EXPECT_FALSE(b.pop(e));
  for (std::uint32_t t = 0; t < 5; ++t)
    b.post(node::make_event(node::EventCode::kBusState, t, t));
  EXPECT_EQ(b.size(), 3u);
  EXPECT_EQ(b.overwritten(), 2u);
  for (std::uint32_t t = 2; t < 5; ++t) {
    ASSERT_TRUE(b.pop(e));
    EXPECT_EQ(e.tick, t);
    EXPECT_EQ(e.args[0], t);
  }
  EXPECT_FALSE(b.pop(e));
}

TEST(Node, FeederPushesAsTheQueueTakesAndRefusesAnUnrepresentablePoint) {
  traj::SpscRing<traj::QueuedPoint, 4> q;
  std::vector<JointVec<double>> pts(6, pose());
  node::QueueFeeder f(pts.data(), pts.size());
  EXPECT_TRUE(f.feed(q));  // not begun: nothing
  EXPECT_EQ(q.size(), 0u);
  f.begin();
  EXPECT_TRUE(f.feed(q));
  EXPECT_EQ(q.size(), 4u);
  EXPECT_EQ(f.next_point(), 4u);
  traj::QueuedPoint p;
  while (q.pop(p) == traj::RingStatus::kOk)
    EXPECT_FALSE(p.last);
  EXPECT_TRUE(f.feed(q));
  EXPECT_EQ(q.size(), 2u);
  ASSERT_EQ(q.pop(p), traj::RingStatus::kOk);
  ASSERT_EQ(q.pop(p), traj::RingStatus::kOk);
  EXPECT_TRUE(p.last);
  pts[1](2) = 1e9;  // beyond Q3.28
  f.begin();
  traj::SpscRing<traj::QueuedPoint, 4> q2;
  EXPECT_FALSE(f.feed(q2));
  EXPECT_EQ(q2.size(), 1u);
  f.stop();
  EXPECT_FALSE(f.feeding());
}

// A path stored in Q3.28 (the product image's table in flash) is pushed as it is, and gives the
// very points the radian path gives through rad_to_q28.
TEST(Node, FeederPushesAQ28TableAsTheRadianPathConverts) {
  std::vector<JointVec<double>> rad(5, pose());
  for (std::size_t i = 0; i < rad.size(); ++i)
    rad[i](1) += 0.01 * static_cast<double>(i);
  std::int32_t table[5][kNumJoints];
  for (std::size_t i = 0; i < rad.size(); ++i) {
    traj::JointVecQ28 v = traj::JointVecQ28::Zero();
    std::size_t bad = 0;
    ASSERT_EQ(traj::rad_to_q28(rad[i], v, &bad), traj::AngleStatus::kOk);
    for (std::size_t j = 0; j < kNumJoints; ++j)
      table[i][j] = v(static_cast<Eigen::Index>(j));
  }
  node::QueueFeeder from_rad(rad.data(), rad.size()), from_q28;
  from_q28.set_points_q28(table, 5);
  EXPECT_EQ(from_q28.count(), 5u);
  traj::SpscRing<traj::QueuedPoint, 8> qa, qb;
  from_rad.begin();
  from_q28.begin();
  ASSERT_TRUE(from_rad.feed(qa));
  ASSERT_TRUE(from_q28.feed(qb));
  ASSERT_EQ(qb.size(), 5u);
  traj::QueuedPoint a, b;
  for (int i = 0; i < 5; ++i) {
    ASSERT_EQ(qa.pop(a), traj::RingStatus::kOk);
    ASSERT_EQ(qb.pop(b), traj::RingStatus::kOk);
    EXPECT_EQ(a.q_q28, b.q_q28) << "point " << i;
    EXPECT_EQ(a.last, b.last);
  }
  EXPECT_TRUE(b.last);
  from_q28.set_points(nullptr, 3);  // back to radians, none: nothing to feed
  from_q28.begin();
  EXPECT_FALSE(from_q28.feeding());
}

// The CiA 402 statusword of each state (docs/protocol.md), and its warning bits.
static_assert(node::firmware_statusword(State::kBoot, false, false, true) ==
              (can::sw::kRemote | can::sw::kSwitchOnDisabled));
static_assert(node::firmware_statusword(State::kFault, false, false, true) ==
              (can::sw::kRemote | can::sw::kFault));
static_assert((node::firmware_statusword(State::kHolding, false, false, false) &
               can::sw::kWarning) != 0u);
static_assert((node::firmware_statusword(State::kTracking, false, true, true) &
               (can::sw::kFeedbackLate | can::sw::kWarning)) ==
              (can::sw::kFeedbackLate | can::sw::kWarning));
// The bus-state EMCY table (docs/protocol.md, "Bus state") is constexpr.
constexpr bool bus_emcy_is(hal::CanBusState from, hal::CanBusState to, std::uint16_t code) {
  can::Emcy e;
  return node::bus_state_emcy(from, to, 1, e) && e.error_code == code;
}
static_assert(bus_emcy_is(hal::CanBusState::kErrorActive, hal::CanBusState::kErrorWarning,
                          can::kEmcyCommunication));
static_assert(bus_emcy_is(hal::CanBusState::kBusOff, hal::CanBusState::kErrorActive,
                          can::kEmcyBusOffRecovered));
