// CAN error frames and bus-state changes at the protocol nodes: the firmware session and the
// drive node over the in-memory bus, each behind a port whose receive() can answer kError (an
// error frame, as SocketCanPort does) and whose bus_state() the test scripts. Error frames are
// skipped without stopping the read, never feed the watchdog; each state change goes out as one
// EMCY with its CiA 301 code; the statusword warns while the controller is not error-active.
#include <gtest/gtest.h>

#include <deque>
#include <memory>
#include <vector>

#include "ffdrive/can/codec.hpp"
#include "ffdrive/hal/memory_bus.hpp"
#include "ffdrive/sim/can_nodes.hpp"
#include "ffdrive/sim/can_session.hpp"
#include "ffdrive/sim/rigid_plant.hpp"

using namespace ffdrive;
using control::Fault;
using control::State;
using hal::CanBusState;

namespace {

JointVec<double> pose() {
  JointVec<double> q;
  q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  return q;
}

// A port in front of a memory-bus port: the error frames of `state_errors` (each moving the bus
// state to its value, as SocketCanPort does on reading one), then `errors_pending` plain ones,
// are read before whatever the bus holds (as if queued ahead of it); otherwise the bus state
// is what the test sets.
class ScriptedPort final : public hal::CanPort {
 public:
  explicit ScriptedPort(hal::CanPort& inner) : inner_(inner) {}
  hal::CanStatus send(const hal::CanFrame& f) override { return inner_.send(f); }
  hal::CanStatus receive(hal::CanFrame& f) override {
    if (!state_errors.empty()) {
      state = state_errors.front();
      state_errors.pop_front();
      ++errors_read;
      return hal::CanStatus::kError;
    }
    if (errors_pending > 0) {
      --errors_pending;
      ++errors_read;
      return hal::CanStatus::kError;
    }
    return inner_.receive(f);
  }
  CanBusState bus_state() const override { return state; }

  std::deque<CanBusState> state_errors;
  int errors_pending = 0;
  int errors_read = 0;
  CanBusState state = CanBusState::kErrorActive;

 private:
  hal::CanPort& inner_;
};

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

struct Rig {
  hal::MemoryBus bus;
  hal::CanPort* fw_inner = bus.open();
  hal::CanPort* drive_inner = bus.open();
  hal::MemoryBus::Port* client = bus.open();  // sees every frame either node sends
  ScriptedPort fw_port{*fw_inner};
  ScriptedPort drive_port{*drive_inner};
  sim::RigidPlant counts{robot::nominal()};
  std::unique_ptr<StillPlant> plant;
  std::unique_ptr<sim::DriveNode> drive;
  std::unique_ptr<sim::FirmwareSession<float>> fw;
  sim::LockstepCycles cycles;
  bool drive_answers = true;

  Rig() {
    counts.reset(pose());
    plant = std::make_unique<StillPlant>(counts.encoder_raw());
    drive = std::make_unique<sim::DriveNode>(drive_port, *plant);
    sim::SessionConfig sc;
    sc.scripted = false;  // enabled at boot, then holding: no trajectory needed
    sc.record_rows = false;
    fw = std::make_unique<sim::FirmwareSession<float>>(
        fw_port, robot::nominal(), std::vector<JointVec<double>>{pose()}, sc, pose());
  }
  // One lockstep tick with a single drain (as the real-time loop's first one); returns whether
  // the feedback was taken.
  bool tick() {
    fw->begin_tick();
    if (drive_answers)
      drive->service();
    fw->drain();
    const bool got = fw->feedback_ready();
    cycles.cycles += 1000;
    fw->finish_tick(cycles);
    return got;
  }
  // EMCYs of `node` the client saw since the last call.
  std::vector<can::Emcy> emcys(std::uint8_t node) {
    std::vector<can::Emcy> out;
    hal::CanFrame h;
    while (client->receive(h) == hal::CanStatus::kOk) {
      can::Emcy e;
      if (h.id == can::emcy_id(node) &&
          can::decode(sim::from_hal(h), node, e) == can::Reject::kNone)
        out.push_back(e);
    }
    return out;
  }
  // The statusword of the last drive feedback the client saw.
  std::uint16_t last_drive_statusword() {
    hal::CanFrame h;
    std::uint16_t w = 0;
    while (client->receive(h) == hal::CanStatus::kOk) {
      can::DriveFeedback fb;
      if (h.id == can::kDriveFeedbackId && can::decode(sim::from_hal(h), fb) == can::Reject::kNone)
        w = fb.statusword;
    }
    return w;
  }
};

}  // namespace

// The code table of docs/protocol.md, every pair of states.
TEST(BusState, EmcyCodeForEveryTransition) {
  constexpr CanBusState kAll[] = {CanBusState::kErrorActive, CanBusState::kErrorWarning,
                                  CanBusState::kErrorPassive, CanBusState::kBusOff};
  for (const CanBusState from : kAll) {
    for (const CanBusState to : kAll) {
      can::Emcy e;
      const bool send = sim::bus_state_emcy(from, to, 3, e);
      SCOPED_TRACE(std::string(hal::to_string(from)) + " -> " + hal::to_string(to));
      if (from == to || to == CanBusState::kBusOff) {
        EXPECT_FALSE(send);  // no change, or off the bus (cannot transmit)
        continue;
      }
      ASSERT_TRUE(send);
      std::uint16_t code = 0;
      if (from == CanBusState::kBusOff)
        code = can::kEmcyBusOffRecovered;
      else if (to == CanBusState::kErrorWarning)
        code = can::kEmcyCommunication;
      else if (to == CanBusState::kErrorPassive)
        code = can::kEmcyCanPassive;
      else
        code = can::kEmcyNoError;
      EXPECT_EQ(e.error_code, code);
      EXPECT_EQ(e.error_register, to == CanBusState::kErrorActive ? 0x00 : 0x11);
      EXPECT_EQ(e.frame_id, static_cast<std::uint16_t>(to));
      EXPECT_EQ(e.count, 3u);
      EXPECT_NE(e.error_code, 0x8110u);  // CAN overrun: not what a state change is
    }
  }
}

// A feedback queued behind three error frames is taken in the same tick: the read goes on
// past kError, and the error frames are counted, not handled.
TEST(BusState, DrainReadsPastErrorFrames) {
  Rig rig;
  for (int i = 0; i < 5; ++i)
    ASSERT_TRUE(rig.tick());
  const std::uint32_t rejected = rig.fw->stats().rejects.total;
  rig.fw->begin_tick();
  rig.drive->service();  // the feedback is queued now
  rig.fw_port.errors_pending = 3;
  rig.fw->drain();
  EXPECT_TRUE(rig.fw->feedback_ready());
  EXPECT_EQ(rig.fw_port.errors_read, 3);
  rig.fw->finish_tick(rig.cycles);
  EXPECT_EQ(rig.fw->stats().bus.rx_errors, 3u);
  EXPECT_EQ(rig.fw->stats().feedback_late, 0u);
  EXPECT_EQ(rig.fw->stats().rejects.total, rejected);  // never handed to the codec
  EXPECT_EQ(rig.fw->stats().bus.transitions, 0u);      // the state did not change
  EXPECT_TRUE(rig.emcys(can::kFirmwareNode).empty());
}

// An error storm is read in slices so that a tick is never held: kMaxErrorsPerRead per drain,
// the rest (and the feedback behind it) on the next drains of the same tick.
TEST(BusState, ErrorStormIsReadInBoundedSlices) {
  Rig rig;
  ASSERT_TRUE(rig.tick());
  constexpr int kSlice = sim::BusStateMonitor::kMaxErrorsPerRead;
  rig.fw->begin_tick();
  rig.drive->service();
  rig.fw_port.errors_pending = 2 * kSlice + 10;
  rig.fw->drain();
  EXPECT_EQ(rig.fw_port.errors_read, kSlice);
  EXPECT_FALSE(rig.fw->feedback_ready());
  rig.fw->drain();
  rig.fw->drain();
  EXPECT_TRUE(rig.fw->feedback_ready());
  EXPECT_EQ(rig.fw->stats().bus.rx_errors, static_cast<std::uint32_t>(2 * kSlice + 10));
  EXPECT_EQ(rig.fw->stats().bus.error_bursts, 2u);
  rig.fw->finish_tick(rig.cycles);
}

// warning -> passive -> bus-off -> restarted -> warning -> active -> passive -> active: one EMCY
// per change (none entering bus-off), the right code, none while the state holds; the
// statusword warns exactly while not error-active; nothing latches.
TEST(BusState, FirmwareReportsEachTransitionOnce) {
  Rig rig;
  for (int i = 0; i < 5; ++i)
    ASSERT_TRUE(rig.tick());
  ASSERT_EQ(rig.fw->controller().state(), State::kHolding);
  rig.emcys(can::kFirmwareNode);
  ASSERT_EQ(rig.fw->statusword() & can::sw::kWarning, 0u);

  struct Step {
    CanBusState state;
    bool emcy;
    std::uint16_t code;
  };
  const Step steps[] = {
      {CanBusState::kErrorWarning, true, can::kEmcyCommunication},
      {CanBusState::kErrorPassive, true, can::kEmcyCanPassive},
      {CanBusState::kBusOff, false, 0},
      {CanBusState::kErrorActive, true, can::kEmcyBusOffRecovered},
      {CanBusState::kErrorWarning, true, can::kEmcyCommunication},
      {CanBusState::kErrorActive, true, can::kEmcyNoError},
      {CanBusState::kErrorPassive, true, can::kEmcyCanPassive},
      {CanBusState::kErrorActive, true, can::kEmcyNoError},
  };
  std::uint32_t n = 0;
  for (const Step& s : steps) {
    SCOPED_TRACE(hal::to_string(s.state));
    rig.fw_port.state = s.state;
    rig.fw_port.errors_pending = 1;  // the error frame that told the port
    for (int i = 0; i < 10; ++i)
      ASSERT_TRUE(rig.tick());  // the feedback keeps coming: lockstep is undisturbed
    ++n;
    const std::vector<can::Emcy> e = rig.emcys(can::kFirmwareNode);
    ASSERT_EQ(e.size(), s.emcy ? 1u : 0u);
    if (s.emcy) {
      EXPECT_EQ(e[0].error_code, s.code);
      EXPECT_EQ(e[0].frame_id, static_cast<std::uint16_t>(s.state));
      EXPECT_EQ(e[0].count, n);
    }
    EXPECT_EQ(rig.fw->bus_state(), s.state);
    const bool warn = (rig.fw->statusword() & can::sw::kWarning) != 0u;
    EXPECT_EQ(warn, s.state != CanBusState::kErrorActive);
  }
  const sim::BusStateStats& b = rig.fw->stats().bus;
  EXPECT_EQ(b.transitions, 8u);
  EXPECT_EQ(b.to_error_warning, 2u);
  EXPECT_EQ(b.to_error_passive, 2u);
  EXPECT_EQ(b.to_bus_off, 1u);
  EXPECT_EQ(b.to_error_active, 3u);
  EXPECT_EQ(b.emcy_sent, 7u);
  EXPECT_EQ(b.rx_errors, 8u);
  EXPECT_EQ(rig.fw->controller().state(), State::kHolding);  // bus-off latched nothing
  EXPECT_EQ(rig.fw->controller().status().faults, 0u);
  EXPECT_EQ(rig.fw->stats().feedback_late, 0u);
}

// Several changes read in one drain (error frames back to back) are each reported, in order.
TEST(BusState, ChangesInOneDrainAreNotMerged) {
  Rig rig;
  for (int i = 0; i < 5; ++i)
    ASSERT_TRUE(rig.tick());
  rig.emcys(can::kFirmwareNode);
  rig.fw_port.state_errors = {CanBusState::kErrorWarning, CanBusState::kErrorPassive,
                              CanBusState::kBusOff, CanBusState::kErrorActive};
  ASSERT_TRUE(rig.tick());
  EXPECT_EQ(rig.fw_port.errors_read, 4);
  const std::vector<can::Emcy> e = rig.emcys(can::kFirmwareNode);
  ASSERT_EQ(e.size(), 3u);
  EXPECT_EQ(e[0].error_code, can::kEmcyCommunication);
  EXPECT_EQ(e[1].error_code, can::kEmcyCanPassive);
  EXPECT_EQ(e[2].error_code, can::kEmcyBusOffRecovered);
  EXPECT_EQ(rig.fw->stats().bus.transitions, 4u);
  EXPECT_EQ(rig.fw->stats().bus.to_bus_off, 1u);
}

// Bus-off with the frames really gone: error frames keep coming, the feedback does not; the
// watchdog latches kWatchdog at T_wd + 1 as it does without them (they never feed it).
TEST(BusState, ErrorFramesNeverFeedTheWatchdog) {
  Rig rig;
  for (int i = 0; i < 20; ++i)
    ASSERT_TRUE(rig.tick());
  ASSERT_EQ(rig.fw->controller().state(), State::kHolding);
  const std::uint32_t t_wd = rig.fw->controller().config().watchdog_ticks;
  rig.fw_port.state = CanBusState::kBusOff;
  rig.drive_answers = false;
  std::uint32_t fired_after = 0;
  for (std::uint32_t k = 1; k <= 2 * t_wd; ++k) {
    rig.fw_port.errors_pending = 5;
    EXPECT_FALSE(rig.tick());
    if (fired_after == 0 && (rig.fw->controller().status().faults & bits(Fault::kWatchdog)) != 0u)
      fired_after = k;
  }
  EXPECT_EQ(rig.fw->stats().bus.rx_errors, 5u * 2u * t_wd);
  EXPECT_EQ(rig.fw->controller().state(), State::kFault);
  EXPECT_GE(fired_after, t_wd);
  EXPECT_LE(fired_after, t_wd + 1);
  EXPECT_EQ(rig.fw->stats().bus.to_bus_off, 1u);
}

// The drive node: error frames skipped (the SYNC behind them still answered), its own EMCYs
// from node 1, the warning bit in its feedback statusword; the firmware counts its EMCYs.
TEST(BusState, DriveReportsItsBusState) {
  Rig rig;
  for (int i = 0; i < 5; ++i)
    ASSERT_TRUE(rig.tick());
  rig.emcys(can::kDriveNode);
  const std::uint32_t drive_emcy = rig.fw->stats().drive_emcy;

  rig.drive_port.errors_pending = 3;
  rig.drive_port.state = CanBusState::kErrorPassive;
  ASSERT_TRUE(rig.tick());  // the SYNC queued behind the error frames was answered
  EXPECT_EQ(rig.drive->stats().bus.rx_errors, 3u);
  std::vector<can::Emcy> e = rig.emcys(can::kDriveNode);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].error_code, can::kEmcyCanPassive);
  EXPECT_EQ(rig.drive->bus_state(), CanBusState::kErrorPassive);

  ASSERT_TRUE(rig.tick());
  EXPECT_NE(rig.last_drive_statusword() & can::sw::kWarning, 0u);
  EXPECT_EQ(rig.fw->stats().drive_emcy, drive_emcy + 1);

  rig.drive_port.state = CanBusState::kErrorActive;
  ASSERT_TRUE(rig.tick());
  e = rig.emcys(can::kDriveNode);
  ASSERT_EQ(e.size(), 1u);
  EXPECT_EQ(e[0].error_code, can::kEmcyNoError);
  ASSERT_TRUE(rig.tick());
  EXPECT_EQ(rig.last_drive_statusword() & can::sw::kWarning, 0u);
  EXPECT_EQ(rig.drive->stats().bus.transitions, 2u);
  EXPECT_EQ(rig.drive->stats().bus.emcy_sent, 2u);
  EXPECT_FALSE(rig.drive->fault());
}
