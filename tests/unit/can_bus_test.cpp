// The protocol path in one process: in-memory bus semantics, the firmware session and the drive
// node over it (rigid plant for speed), the feedback watchdog, malformed frames, client
// commands and the drive's command timeout.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "ffdrive/can/codec.hpp"
#include "ffdrive/hal/memory_bus.hpp"
#include "ffdrive/sim/can_nodes.hpp"
#include "ffdrive/sim/can_session.hpp"
#include "ffdrive/sim/rigid_plant.hpp"

using namespace ffdrive;
using control::Fault;
using control::State;

namespace {

JointVec<double> pose() {
  JointVec<double> q;
  q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  return q;
}

// A smooth joint move of `ticks` points (quintic blend).
std::vector<JointVec<double>> move(int ticks) {
  JointVec<double> d;
  d << 0.2, -0.15, 0.1, 0.3, 0.2, -0.25;
  std::vector<JointVec<double>> pts;
  for (int k = 0; k < ticks; ++k) {
    const double s = static_cast<double>(k) / (ticks - 1);
    pts.push_back(pose() + s * s * s * (10.0 - 15.0 * s + 6.0 * s * s) * d);
  }
  return pts;
}

hal::CanFrame frame(const can::Frame& f) {
  return sim::to_hal(f);
}

// A plant that does not move: fixed encoder counts (cheap ticks for long runs).
class StillPlant final : public sim::DrivePlant {
 public:
  explicit StillPlant(const std::array<std::uint32_t, kNumJoints>& raw) : raw_(raw) {}
  void set_motor_torque(const JointVec<double>& t) override { last_torque = t; }
  void advance_1ms() override { ++steps; }
  std::array<std::uint32_t, kNumJoints> encoders() const override { return raw_; }
  void set_encoders(const std::array<std::uint32_t, kNumJoints>& raw) { raw_ = raw; }
  void set_brakes(const std::array<bool, kNumJoints>& engaged) override {
    brakes = engaged;
    ++brake_calls;
  }
  std::array<bool, kNumJoints> brakes{};
  int brake_calls = 0;
  std::uint8_t saturated_mask() const override { return 0; }
  JointVec<double> motor_torque_actual_Nm() const override { return last_torque; }
  void record(sim::LogRow& row) const override { row.time_s = static_cast<double>(steps) * 1e-3; }
  JointVec<double> last_torque = JointVec<double>::Zero();
  std::uint64_t steps = 0;

 private:
  std::array<std::uint32_t, kNumJoints> raw_;
};

// Bus, drive on a still plant at pose(), firmware session in command mode (enabled at boot).
struct StillRig {
  hal::MemoryBus bus;
  hal::CanPort* fw_port = bus.open();
  hal::CanPort* drive_port = bus.open();
  hal::MemoryBus::Port* client = bus.open();
  sim::RigidPlant counts{robot::nominal()};
  std::unique_ptr<StillPlant> plant;
  std::unique_ptr<sim::DriveNode> drive;
  std::unique_ptr<sim::FirmwareSession<float>> fw;
  sim::LockstepCycles cycles;

  explicit StillRig(sim::SessionConfig sc = {}) {
    counts.reset(pose());
    plant = std::make_unique<StillPlant>(counts.encoder_raw());
    drive = std::make_unique<sim::DriveNode>(*drive_port, *plant);
    sc.scripted = false;
    sc.record_rows = false;
    fw = std::make_unique<sim::FirmwareSession<float>>(
        *fw_port, robot::nominal(), std::vector<JointVec<double>>{pose()}, sc, pose());
  }
  // One lockstep tick; returns whether the feedback came.
  bool tick() {
    fw->begin_tick();
    drive->service();
    fw->drain();
    const bool got = fw->feedback_ready();
    cycles.cycles += 1000;
    fw->finish_tick(cycles);
    return got;
  }
  void drain_client() {
    hal::CanFrame h;
    while (client->receive(h) == hal::CanStatus::kOk) {
    }
  }
};

}  // namespace

TEST(MemoryBus, BroadcastsToOthersInOrderAndCountsOverflow) {
  hal::MemoryBus bus;
  auto* a = bus.open();
  auto* b = bus.open();
  auto* c = bus.open();
  hal::CanFrame f;
  for (std::uint32_t i = 0; i < 3; ++i) {
    f.id = 0x100 + i;
    ASSERT_EQ(a->send(f), hal::CanStatus::kOk);
  }
  EXPECT_EQ(a->pending(), 0u);  // never back to the sender
  for (auto* p : {b, c}) {
    for (std::uint32_t i = 0; i < 3; ++i) {
      ASSERT_EQ(p->receive(f), hal::CanStatus::kOk);
      EXPECT_EQ(f.id, 0x100 + i);
    }
    EXPECT_EQ(p->receive(f), hal::CanStatus::kWouldBlock);
  }
  for (std::size_t i = 0; i < hal::MemoryBus::kQueueFrames + 5; ++i)
    a->send(f);
  EXPECT_EQ(b->pending(), hal::MemoryBus::kQueueFrames);
  EXPECT_EQ(b->overflows(), 5u);
  bus.set_up(false);
  EXPECT_EQ(a->send(f), hal::CanStatus::kNetworkDown);
  bus.set_up(true);
  f.len = 9;
  f.fd = false;
  EXPECT_EQ(a->send(f), hal::CanStatus::kError);  // a classic frame cannot carry 9 bytes
  EXPECT_NE(bus.open(), nullptr);                 // fourth port
  EXPECT_EQ(bus.open(), nullptr);                 // no fifth
}

// The whole protocol on a rigid plant: the run completes, is deterministic, and every command
// frame carries target + offset = the controller's saturated motor torque.
TEST(CanSession, ScriptedRunOverTheMemoryBus) {
  sim::BusRunConfig cfg;
  cfg.rigid_plant = true;
  cfg.rigid_substeps = 1;  // one RK4 step per tick: plenty here, and cheap under ASan
  cfg.session.settle_s = 0.05;
  cfg.session.after_stop_s = 0.1;
  const auto pts = move(400);
  const sim::BusRunResult a = sim::run_over_memory_bus(pts, cfg);
  ASSERT_TRUE(a.ok) << a.message;
  EXPECT_TRUE(a.completed);
  EXPECT_EQ(a.session.rejects.total, 0u);
  EXPECT_EQ(a.session.feedback_late, 0u);
  EXPECT_EQ(a.drive.commands, a.drive.syncs);
  EXPECT_EQ(a.drive.held_ticks, 0u);
  EXPECT_EQ(a.drive.slew_limited, 0u);  // the firmware's commands respect the rate already
  EXPECT_EQ(a.drive.quick_stops, 0u);
  EXPECT_EQ(a.log.size(), a.session.ticks);
  // 1 + settle (50) + path (400 + the 2-tick lookahead) + after (100).
  EXPECT_NEAR(static_cast<double>(a.log.size()), 1 + 50 + 402 + 100, 2.0);
  double max_err = 0.0;
  for (const auto& r : a.log)
    max_err = std::max(max_err, (r.q_ref_rad - r.q_meas_rad).cwiseAbs().maxCoeff());
  EXPECT_LT(max_err, 0.01);  // tracks on the perfect-model plant
  const sim::BusRunResult b = sim::run_over_memory_bus(pts, cfg);
  ASSERT_EQ(b.log.size(), a.log.size());
  for (std::size_t i = 0; i < a.log.size(); ++i) {
    ASSERT_EQ(a.log[i].tau_command_Nm, b.log[i].tau_command_Nm) << "tick " << i;
    ASSERT_EQ(a.log[i].q_meas_rad, b.log[i].q_meas_rad) << "tick " << i;
  }
}

// The torque-actual TPDO2 (identification runs): every tick's row gets the drive's measured
// torque of that SYNC (to the wire's 1 µN·m), and it never changes what the controller does.
TEST(CanSession, TorqueActualReachesTheRowsAndNeverTheControl) {
  sim::BusRunConfig cfg;
  cfg.rigid_plant = true;
  cfg.rigid_substeps = 1;
  cfg.session.settle_s = 0.05;
  cfg.session.after_stop_s = 0.05;
  const auto pts = move(200);
  const sim::BusRunResult plain = sim::run_over_memory_bus(pts, cfg);
  ASSERT_TRUE(plain.ok) << plain.message;
  EXPECT_EQ(plain.session.torque_on_time, 0u);
  cfg.drive.send_torque_actual = true;
  cfg.session.expect_torque_actual = true;
  const sim::BusRunResult mapped = sim::run_over_memory_bus(pts, cfg);
  ASSERT_TRUE(mapped.ok) << mapped.message;
  EXPECT_EQ(mapped.session.rejects.total, 0u);
  EXPECT_EQ(mapped.session.torque_on_time, mapped.session.ticks);
  EXPECT_EQ(mapped.session.torque_missing, 0u);
  EXPECT_EQ(mapped.session.stale_torque, 0u);
  EXPECT_EQ(mapped.drive.torque_frames, mapped.drive.syncs);
  ASSERT_EQ(mapped.controller_rows.size(), plain.controller_rows.size());
  ASSERT_EQ(mapped.plant_rows.size(), mapped.controller_rows.size());
  double max_diff_Nm = 0.0, max_abs_Nm = 0.0;
  for (std::size_t i = 0; i < mapped.controller_rows.size(); ++i) {
    ASSERT_EQ(mapped.controller_rows[i].tau_command_Nm, plain.controller_rows[i].tau_command_Nm)
        << "tick " << i;
    const JointVec<double>& bus = mapped.controller_rows[i].motor_torque_actual_Nm;
    const JointVec<double>& truth = mapped.plant_rows[i].motor_torque_actual_Nm;
    max_diff_Nm = std::max(max_diff_Nm, (bus - truth).cwiseAbs().maxCoeff());
    max_abs_Nm = std::max(max_abs_Nm, truth.cwiseAbs().maxCoeff());
  }
  EXPECT_LE(max_diff_Nm, 0.5e-6 + 1e-12);  // rounding to 1 µN·m, nothing else
  EXPECT_GT(max_abs_Nm, 0.05);             // and the torques are not trivially zero
}

// A session that expects the torque actual of a drive that does not map it: the feedback is
// there, the inputs are not; such ticks are counted, never silently filled.
TEST(CanSession, MissingTorqueActualIsCounted) {
  sim::SessionConfig sc;
  sc.expect_torque_actual = true;
  StillRig rig(sc);
  rig.fw->begin_tick();
  rig.drive->service();
  rig.fw->drain();
  EXPECT_TRUE(rig.fw->feedback_ready());
  EXPECT_FALSE(rig.fw->inputs_ready());
  rig.cycles.cycles += 1000;
  rig.fw->finish_tick(rig.cycles);
  EXPECT_EQ(rig.fw->stats().torque_missing, 1u);
  EXPECT_EQ(rig.fw->stats().torque_on_time, 0u);
  // A torque actual for another SYNC is stale, not taken.
  rig.fw->begin_tick();
  can::DriveTorque t;
  t.sync_counter = 200;
  can::Frame f;
  ASSERT_EQ(can::encode(t, f), can::Reject::kNone);
  rig.fw->handle(f);
  EXPECT_EQ(rig.fw->stats().stale_torque, 1u);
  EXPECT_EQ(rig.fw->stats().rejects.total, 0u);
}

TEST(CanSession, CommandFramesCarryTheSplitTorque) {
  StillRig rig;
  rig.drain_client();
  for (int i = 0; i < 50; ++i)
    ASSERT_TRUE(rig.tick());
  ASSERT_EQ(rig.fw->controller().state(), State::kHolding);
  // The last RPDO on the bus, seen by the client port.
  hal::CanFrame h;
  can::DriveCommand last;
  bool seen = false;
  while (rig.client->receive(h) == hal::CanStatus::kOk) {
    if (h.id == can::kDriveCommandId) {
      ASSERT_EQ(can::decode(sim::from_hal(h), last), can::Reject::kNone);
      seen = true;
    }
  }
  ASSERT_TRUE(seen);
  EXPECT_EQ(last.controlword, can::kCwEnableOperation);
  const auto& st = rig.fw->controller().status();
  const auto& cfg = rig.fw->controller().config();
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto i = static_cast<Eigen::Index>(j);
    const double motor = static_cast<double>(st.torque.command(i) / cfg.gear_ratio(i));
    const double ff = static_cast<double>(st.torque.feedforward(i) / cfg.gear_ratio(i));
    EXPECT_NEAR(last.target_torque_uNm[j] + last.torque_offset_uNm[j], motor * 1e6, 2.0) << j;
    EXPECT_NEAR(last.torque_offset_uNm[j], ff * 1e6, 1.0) << j;
    // The drive applied exactly target + offset.
    EXPECT_DOUBLE_EQ(rig.plant->last_torque(i),
                     static_cast<double>(static_cast<std::int64_t>(last.target_torque_uNm[j]) +
                                         last.torque_offset_uNm[j]) *
                         1e-6);
  }
}

// No feedback: the watchdog latches after its tolerance, even while commands arrive every tick
// (only the drive's feedback for the current SYNC feeds it).
TEST(CanSession, WatchdogFiresWhenOnlyNonMotionFramesArrive) {
  StillRig rig;
  for (int i = 0; i < 20; ++i)
    ASSERT_TRUE(rig.tick());
  ASSERT_EQ(rig.fw->controller().state(), State::kHolding);
  const std::uint32_t t_wd = rig.fw->controller().config().watchdog_ticks;
  rig.bus.drop_id(can::kDriveFeedbackId);
  std::uint32_t fired_after = 0;
  for (std::uint32_t k = 1; k <= 2 * t_wd; ++k) {
    can::Frame f;
    ASSERT_EQ(
        can::encode(can::Command{can::CommandCode::kStatusRequest, static_cast<std::uint8_t>(k), 0},
                    f),
        can::Reject::kNone);
    rig.client->send(frame(f));
    EXPECT_FALSE(rig.tick());
    if (fired_after == 0 && (rig.fw->controller().status().faults & bits(Fault::kWatchdog)) != 0u)
      fired_after = k;
  }
  EXPECT_EQ(rig.fw->controller().state(), State::kFault);
  EXPECT_EQ(fired_after, t_wd + 1) << "the watchdog latches in the (T_wd + 1)-th blind tick";
  EXPECT_EQ(rig.fw->stats().commands, 2 * t_wd);
}

// The session's event log: one line per fault as it latches (name and stop category, the tick),
// the quick stop handed to the drive while blind, and back when the fault is cleared.
namespace {
struct CaptureLog final : hal::Log {
  std::vector<std::string> lines;
  void write(const char* line) override { lines.emplace_back(line); }
  int count(const std::string& text) const {
    int n = 0;
    for (const auto& l : lines)
      n += l.find(text) != std::string::npos ? 1 : 0;
    return n;
  }
};
}  // namespace

TEST(CanSession, EventLogHasALinePerFaultQuickStopAndClear) {
  StillRig rig;
  CaptureLog log;
  rig.fw->set_log(&log);
  for (int i = 0; i < 20; ++i)
    ASSERT_TRUE(rig.tick());
  EXPECT_TRUE(log.lines.empty()) << log.lines.front();
  const std::uint32_t t_wd = rig.fw->controller().config().watchdog_ticks;
  rig.bus.drop_id(can::kDriveFeedbackId);
  for (std::uint32_t k = 0; k < 2 * t_wd; ++k)
    rig.tick();
  ASSERT_EQ(rig.fw->controller().state(), State::kFault);
  EXPECT_EQ(log.count("fault latched: watchdog (stop category 1)"), 1);
  EXPECT_EQ(log.count("quick stop handed to the drive"), 1);
  // The tick of the latch is in the line: 20 fresh ticks, then T_wd + 1 without.
  EXPECT_EQ(log.count("tick " + std::to_string(20 + t_wd) + ": fault latched: watchdog"), 1)
      << log.lines.front();
  rig.bus.drop_id(0xFFFFFFFFu);
  for (int i = 0; i < 5; ++i)
    rig.tick();
  ASSERT_EQ(rig.fw->controller().clear_fault(), control::Refusal::kNone);
  rig.tick();
  EXPECT_EQ(log.count("faults cleared"), 1);
  EXPECT_EQ(log.count("quick stop ended"), 1);
  EXPECT_EQ(log.lines.size(), 4u);
}

// Feedback at 0.7·T_wd (13 of every 14 feedback frames lost) for 10^5 ticks: no trip. The
// controller stays disabled (its watchdog runs in every state after boot) so that the loop is
// cheap enough for the sanitizer build.
TEST(CanSession, FeedbackAtSevenTenthsOfTheWatchdogNeverTrips) {
  sim::SessionConfig sc;
  sc.auto_enable = false;
  StillRig rig(sc);
  for (int i = 0; i < 20; ++i)
    ASSERT_TRUE(rig.tick());
  ASSERT_EQ(rig.fw->controller().state(), State::kDisabled);
  const std::uint32_t every = rig.fw->controller().config().watchdog_ticks * 7 / 10;
  for (std::uint32_t k = 0; k < 100'000; ++k) {
    rig.bus.drop_id(k % every == 0 ? 0xFFFFFFFFu : can::kDriveFeedbackId);
    rig.tick();
    rig.drain_client();
  }
  EXPECT_EQ(rig.fw->controller().state(), State::kDisabled);
  EXPECT_EQ(rig.fw->controller().status().faults, 0u);
  EXPECT_EQ(rig.fw->controller().status().fault_history & bits(Fault::kWatchdog), 0u);
  EXPECT_GT(rig.fw->stats().feedback_late, 90'000u);
  EXPECT_EQ(rig.fw->stats().max_late_run, every - 1);
}

// Malformed frames: refused by reason, counted, one EMCY per tick at most, never a setpoint.
TEST(CanSession, MalformedFramesAreCountedAndIgnored) {
  StillRig rig;
  for (int i = 0; i < 10; ++i)
    ASSERT_TRUE(rig.tick());
  rig.drain_client();
  can::Frame good;
  ASSERT_EQ(can::encode(can::Command{can::CommandCode::kDisable, 1, 0}, good), can::Reject::kNone);
  can::Frame short_cmd = good;
  short_cmd.len = 7;
  can::Frame reserved = good;
  reserved.data[5] = 1;
  can::Frame unknown;
  unknown.id = 0x123;
  unknown.len = 2;
  // A well-formed feedback for a SYNC long gone, with wild positions: stale, never used.
  can::DriveFeedback old;
  old.sync_counter = 3;
  old.position_counts = {1u << 30, 1u << 30, 1u << 30, 1u << 30, 1u << 30, 1u << 30};
  can::Frame stale;
  ASSERT_EQ(can::encode(old, stale), can::Reject::kNone);
  can::Frame fb_classic = stale;  // the feedback id as a classic 8-byte frame
  fb_classic.fd = false;
  fb_classic.len = 8;

  const JointVec<float> q_before = rig.fw->controller().status().q_rad;
  for (const can::Frame* f : {&short_cmd, &reserved, &unknown, &fb_classic})
    rig.client->send(frame(*f));
  rig.tick();
  rig.client->send(frame(stale));  // arrives after this tick's feedback
  rig.tick();
  const auto& s = rig.fw->stats();
  EXPECT_EQ(s.rejects.total, 4u);
  EXPECT_EQ(s.rejects.by_reason[static_cast<std::size_t>(can::Reject::kWrongLength)], 1u);
  EXPECT_EQ(s.rejects.by_reason[static_cast<std::size_t>(can::Reject::kReservedNonZero)], 1u);
  EXPECT_EQ(s.rejects.by_reason[static_cast<std::size_t>(can::Reject::kUnknownId)], 1u);
  EXPECT_EQ(s.rejects.by_reason[static_cast<std::size_t>(can::Reject::kWrongFormat)], 1u);
  EXPECT_EQ(s.stale_feedback, 1u);
  EXPECT_EQ(s.commands, 0u);  // the refused disable never ran
  EXPECT_EQ(rig.fw->controller().state(), State::kHolding);
  EXPECT_LT((rig.fw->controller().status().q_rad - q_before).cwiseAbs().maxCoeff(), 1e-6f);
  int emcy = 0, replies = 0;
  hal::CanFrame h;
  while (rig.client->receive(h) == hal::CanStatus::kOk) {
    emcy += h.id == can::emcy_id(can::kFirmwareNode) ? 1 : 0;
    replies += h.id == can::kFwReplyId ? 1 : 0;
  }
  EXPECT_EQ(emcy, 1);  // four bad frames in one tick: one EMCY
  EXPECT_EQ(replies, 0);
}

TEST(CanSession, ClientCommandsGetTheirReplies) {
  sim::SessionConfig sc;
  sc.auto_enable = false;
  StillRig rig(sc);
  for (int i = 0; i < 5; ++i)
    rig.tick();
  rig.drain_client();
  auto ask = [&](can::CommandCode c, std::uint8_t token, std::uint8_t arg = 0) {
    can::Frame f;
    EXPECT_EQ(can::encode(can::Command{c, token, arg}, f), can::Reject::kNone);
    rig.client->send(frame(f));
    rig.tick();
    hal::CanFrame h;
    can::Reply r;
    while (rig.client->receive(h) == hal::CanStatus::kOk) {
      if (h.id == can::kFwReplyId && can::decode(sim::from_hal(h), r) == can::Reject::kNone &&
          r.token == token)
        return r;
    }
    ADD_FAILURE() << "no reply to token " << static_cast<int>(token);
    return can::Reply{};
  };
  can::Reply r = ask(can::CommandCode::kStatusRequest, 1);
  EXPECT_EQ(r.result, can::kResultAccepted);
  EXPECT_EQ(r.state, static_cast<std::uint8_t>(State::kDisabled));
  r = ask(can::CommandCode::kStart, 2);
  EXPECT_EQ(r.result, static_cast<std::uint8_t>(control::Refusal::kWrongState));
  r = ask(can::CommandCode::kSetMethod, 3, 0);
  EXPECT_EQ(r.result, can::kResultAccepted);
  r = ask(can::CommandCode::kEnable, 4);
  EXPECT_EQ(r.result, can::kResultAccepted);
  EXPECT_EQ(r.state, static_cast<std::uint8_t>(State::kHolding));
  EXPECT_EQ(r.statusword & (can::sw::kOperationEnabled | can::sw::kVoltageEnabled),
            can::sw::kOperationEnabled | can::sw::kVoltageEnabled);
  r = ask(can::CommandCode::kClearFault, 5);
  EXPECT_EQ(r.result, static_cast<std::uint8_t>(control::Refusal::kWrongState));
  r = ask(can::CommandCode::kDisable, 6);
  EXPECT_EQ(r.result, can::kResultAccepted);
  EXPECT_EQ(r.state, static_cast<std::uint8_t>(State::kDisabled));
}

// Set payload over the bus (0x610 code 0x08, FD 48): every refusal answered in the reply's
// result with the token echoed, the state kept; accepted, the controller carries it from the
// next tick.
TEST(CanSession, SetPayloadIsAnsweredWithItsResult) {
  sim::SessionConfig sc;
  sc.auto_enable = false;
  StillRig rig(sc);
  for (int i = 0; i < 5; ++i)
    rig.tick();
  rig.drain_client();
  auto send = [&](const can::Command& c) {
    can::Frame f;
    EXPECT_EQ(can::encode(c, f), can::Reject::kNone);
    rig.client->send(frame(f));
  };
  auto payload_cmd = [](std::uint8_t token, const robot::Payload& p) {
    can::Command c{can::CommandCode::kSetPayload, token, 0, {}};
    EXPECT_EQ(can::payload_to_wire(p, c.payload), can::Reject::kNone);
    return c;
  };
  // The replies of this tick, by token.
  auto replies = [&]() {
    rig.tick();
    std::map<int, can::Reply> by_token;
    hal::CanFrame h;
    can::Reply r;
    while (rig.client->receive(h) == hal::CanStatus::kOk) {
      if (h.id == can::kFwReplyId && can::decode(sim::from_hal(h), r) == can::Reject::kNone)
        by_token[r.token] = r;
    }
    return by_token;
  };
  const robot::Payload nominal = robot::payload_of(robot::nominal());
  auto result = [](control::Refusal r) { return static_cast<std::uint8_t>(r); };

  // Disabled: accepted; a second one in the same tick waits for the first to land.
  send(payload_cmd(1, robot::scaled_payload(robot::nominal(), 1.5)));
  send(payload_cmd(2, nominal));
  auto r = replies();
  ASSERT_EQ(r.count(1), 1u);
  EXPECT_EQ(r[1].code, static_cast<std::uint8_t>(can::CommandCode::kSetPayload));
  EXPECT_EQ(r[1].result, can::kResultAccepted);
  EXPECT_EQ(r[1].state, static_cast<std::uint8_t>(State::kDisabled));
  EXPECT_EQ(r[2].result, result(control::Refusal::kPayloadPending));
  EXPECT_EQ(rig.fw->controller().payload().mass_kg, 1.5);

  // Every payload rule, one reply each.
  robot::Payload heavy = nominal, far = nominal, indefinite = nominal, flat = nominal,
                 massless = nominal;
  heavy.mass_kg = 12.0;
  far.com_m = Vec3<double>(0.0, 0.25, 0.2);
  indefinite.inertia_com_kgm2(0, 0) = -1e-4;
  flat.inertia_com_kgm2(2, 2) = 0.0070;
  massless.mass_kg = 0.0;
  send(payload_cmd(10, heavy));
  send(payload_cmd(11, far));
  send(payload_cmd(12, indefinite));
  send(payload_cmd(13, flat));
  send(payload_cmd(14, massless));
  r = replies();
  EXPECT_EQ(r[10].result, result(control::Refusal::kPayloadMass));
  EXPECT_EQ(r[11].result, result(control::Refusal::kPayloadCom));
  EXPECT_EQ(r[12].result, result(control::Refusal::kPayloadInertia));
  EXPECT_EQ(r[13].result, result(control::Refusal::kPayloadTriangle));
  EXPECT_EQ(r[14].result, result(control::Refusal::kPayloadInertiaWithoutMass));
  for (int t = 10; t <= 14; ++t) {
    EXPECT_EQ(r[t].token, t);
    EXPECT_EQ(r[t].state, static_cast<std::uint8_t>(State::kDisabled));
  }
  EXPECT_EQ(rig.fw->controller().payload().mass_kg, 1.5);

  // Tracking: the state forbids it (start and set payload in the same tick, in that order).
  send(can::Command{can::CommandCode::kEnable, 20, 0});
  r = replies();
  ASSERT_EQ(r[20].result, can::kResultAccepted);
  send(can::Command{can::CommandCode::kStart, 21, 0});
  send(payload_cmd(22, nominal));
  r = replies();
  ASSERT_EQ(r[21].result, can::kResultAccepted);
  EXPECT_EQ(r[22].result, result(control::Refusal::kWrongState));
  EXPECT_EQ(r[22].state, static_cast<std::uint8_t>(State::kTracking));
  for (int i = 0; i < 5; ++i)
    rig.tick();
  ASSERT_EQ(rig.fw->controller().state(), State::kHolding);
  // Holding: accepted, in force from the next tick.
  send(payload_cmd(23, nominal));
  r = replies();
  EXPECT_EQ(r[23].result, can::kResultAccepted);
  EXPECT_EQ(r[23].state, static_cast<std::uint8_t>(State::kHolding));
  EXPECT_EQ(rig.fw->controller().payload().mass_kg, 3.0);
  EXPECT_EQ(rig.fw->controller().status().payload_changes, 3u);  // boot (3 kg), 1.5 kg, 3 kg
  // A malformed one (reserved byte set) gets no reply, only the EMCY of a refused frame.
  can::Frame f;
  ASSERT_EQ(can::encode(payload_cmd(24, nominal), f), can::Reject::kNone);
  f.data[3] = 1;
  rig.client->send(frame(f));
  r = replies();
  EXPECT_EQ(r.count(24), 0u);
  EXPECT_EQ(
      rig.fw->stats().rejects.by_reason[static_cast<std::size_t>(can::Reject::kReservedNonZero)],
      1u);
}

namespace {

// The drive node alone on a bus, played by a master port: SYNCs and commands by hand, the
// feedback's statusword read back.
struct DriveBench {
  hal::MemoryBus bus;
  hal::CanPort* master = bus.open();
  hal::CanPort* drive_port = bus.open();
  StillPlant plant;
  sim::DriveNode drive;
  std::uint8_t counter = 0;
  std::uint16_t statusword = 0;

  DriveBench(const std::array<std::uint32_t, kNumJoints>& raw, const sim::DriveNodeConfig& dc)
      : plant(raw), drive(*drive_port, plant, dc) {}

  void send(const can::Frame& f) {
    master->send(frame(f));
    drive.service();
  }
  void sync() {
    counter = can::next_sync_counter(counter);
    can::Frame f;
    ASSERT_EQ(can::encode(can::Sync{counter}, f), can::Reject::kNone);
    send(f);
    hal::CanFrame h;
    while (master->receive(h) == hal::CanStatus::kOk) {
      can::DriveFeedback fb;
      if (h.id == can::kDriveFeedbackId && can::decode(sim::from_hal(h), fb) == can::Reject::kNone)
        statusword = fb.statusword;
    }
  }
  // The command answering the current SYNC, every axis alike.
  void command(std::int32_t target_uNm, std::uint16_t cw, std::int32_t offset_uNm = 0) {
    can::DriveCommand c;
    c.sync_counter = counter;
    c.controlword = cw;
    c.target_torque_uNm.fill(target_uNm);
    c.torque_offset_uNm.fill(offset_uNm);
    can::Frame f;
    ASSERT_EQ(can::encode(c, f), can::Reject::kNone);
    send(f);
  }
  void tick(std::uint16_t cw, std::int32_t target_uNm, std::int32_t offset_uNm = 0) {
    sync();
    command(target_uNm, cw, offset_uNm);
  }
};

sim::DriveNodeConfig drive_config(std::uint32_t command_timeout_syncs = 10) {
  sim::DriveNodeConfig dc;
  dc.command_timeout_syncs = command_timeout_syncs;
  const robot::Description& d = robot::nominal();
  dc.tuning = sim::commission_drive(d, (d.q_min_rad + d.q_max_rad) * 0.5);
  return dc;
}

}  // namespace

// The drive alone: SYNCs without commands hold the last torque, then remove it (a latched
// drive fault, reported in the statusword) until a fault reset.
TEST(CanDrive, CommandTimeoutRemovesTorqueUntilReset) {
  DriveBench b({}, drive_config(5));
  b.tick(can::kCwEnableOperation, 250000);
  EXPECT_DOUBLE_EQ(b.plant.last_torque(0), 0.25);
  // The first SYNC closes the commanded period; the next five find no command: held.
  for (int i = 0; i < 6; ++i) {
    b.sync();
    EXPECT_DOUBLE_EQ(b.plant.last_torque(0), 0.25) << i;
  }
  EXPECT_FALSE(b.drive.fault());
  EXPECT_EQ(b.drive.stats().held_ticks, 5u);
  b.sync();  // the sixth period without a command: torque off
  EXPECT_TRUE(b.drive.fault());
  EXPECT_DOUBLE_EQ(b.plant.last_torque(0), 0.0);
  EXPECT_EQ(b.drive.stats().timeouts, 1u);
  b.command(250000, can::kCwEnableOperation);  // still latched
  EXPECT_DOUBLE_EQ(b.plant.last_torque(0), 0.0);
  b.tick(can::kCwFaultReset, 0);
  EXPECT_FALSE(b.drive.fault());
  b.tick(can::kCwEnableOperation, 100000);
  EXPECT_DOUBLE_EQ(b.plant.last_torque(0), 0.1);
  // A command for an old SYNC is stale, a malformed one refused and counted.
  can::DriveCommand old;
  old.sync_counter = static_cast<std::uint8_t>(b.counter == 1 ? 240 : b.counter - 1);
  can::Frame f;
  ASSERT_EQ(can::encode(old, f), can::Reject::kNone);
  b.master->send(frame(f));
  f.len = 48;
  b.send(f);
  EXPECT_EQ(b.drive.stats().stale_commands, 1u);
  EXPECT_EQ(b.drive.stats().rejects.total, 1u);
  EXPECT_DOUBLE_EQ(b.plant.last_torque(0), 0.1);
}

// Quick stop (controlword 0x0002): the drive holds on its own motor encoder with the offset as
// hold torque, τ = offset + kp·(θ₀ − θ) − kd·ω, slew-limited; "enable operation" hands back.
TEST(CanDrive, QuickStopHoldsOnTheDrivesOwnEncoder) {
  std::array<std::uint32_t, kNumJoints> raw{};
  raw.fill(0xFFFFFFF0u);  // near the counter wrap: the hold's differences are modular
  const sim::DriveNodeConfig dc = drive_config();
  DriveBench b(raw, dc);
  const double offset_Nm = 0.02;
  b.tick(can::kCwEnableOperation, 10000, 20000);
  EXPECT_NEAR(b.plant.last_torque(0), 0.03, 1e-12);
  b.tick(can::kCwQuickStop, 500000, 20000);  // the target is not applied in a quick stop
  EXPECT_TRUE(b.drive.quick_stop_active());
  EXPECT_EQ(b.drive.stats().quick_stops, 1u);
  for (Eigen::Index j = 0; j < 6; ++j)
    EXPECT_NEAR(b.plant.last_torque(j), offset_Nm, 1e-12) << j;  // θ = θ₀, ω = 0
  b.sync();
  using namespace can::sw;
  EXPECT_EQ(b.statusword & (kOperationEnabled | kQuickStopOff | kFault),
            kOperationEnabled);  // CiA 402 "quick stop active"
  // The arm moves 3 counts on every axis within the next millisecond (across the wrap).
  for (auto& r : raw)
    r += 3u;
  b.plant.set_encoders(raw);
  b.sync();  // no command for the last SYNC: the quick stop goes on (held)
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto i = static_cast<Eigen::Index>(j);
    const double dtheta = 3.0 * dc.tuning.rad_per_count[j];
    double expect = offset_Nm - dc.tuning.kp_Nm_per_rad[j] * dtheta -
                    dc.tuning.kd_Nms_per_rad[j] * dtheta / 1e-3;
    expect = std::max(expect, offset_Nm - dc.tuning.rate_Nm_per_ms[j] - 2e-6);
    EXPECT_NEAR(b.plant.last_torque(i), expect, 1e-9) << j;
    EXPECT_LT(b.plant.last_torque(i), offset_Nm) << "braking against the motion";
  }
  EXPECT_EQ(b.drive.stats().quick_stop_ticks, 2u);  // the commanded millisecond and the held one
  EXPECT_EQ(b.drive.stats().quick_stop_saturated, 0u);
  // Enable operation hands the axis back to the firmware's command.
  b.command(0, can::kCwEnableOperation, 20000);
  EXPECT_FALSE(b.drive.quick_stop_active());
  b.sync();
  EXPECT_EQ(b.statusword & (kOperationEnabled | kQuickStopOff), kOperationEnabled | kQuickStopOff);
}

// Holding brakes: "shutdown" after operation keeps the torque while the brakes close
// (brake_engage_ms), then removes it; "disable voltage" removes it at once and the brakes close
// after the same delay; "enable operation" opens them once the torque is back.
TEST(CanDrive, HoldingBrakesCloseOnShutdownAndOpenOnEnable) {
  DriveBench b({}, drive_config());
  const std::uint32_t engage_ms = drive_config().tuning.brake_engage_ms;
  ASSERT_GE(engage_ms, 2u);
  b.tick(can::kCwEnableOperation, 30000);
  EXPECT_DOUBLE_EQ(b.plant.last_torque(1), 0.03);
  EXPECT_EQ(b.plant.brake_calls, 0) << "never braked before: nothing to open";
  for (std::uint32_t k = 1; k < engage_ms; ++k) {
    b.tick(can::kCwShutdown, 0);
    EXPECT_DOUBLE_EQ(b.plant.last_torque(1), 0.03) << "held while the brakes close, ms " << k;
    EXPECT_FALSE(b.drive.braked());
  }
  b.tick(can::kCwShutdown, 0);
  EXPECT_TRUE(b.drive.braked());
  EXPECT_TRUE(b.plant.brakes[0] && b.plant.brakes[5]);
  EXPECT_DOUBLE_EQ(b.plant.last_torque(1), 0.0);
  EXPECT_EQ(b.drive.stats().brake_engagements, 1u);
  // Enable again: the torque comes back (within one slew step here), then the brakes open.
  b.tick(can::kCwEnableOperation, 30000);
  EXPECT_DOUBLE_EQ(b.plant.last_torque(1), 0.03);
  EXPECT_FALSE(b.drive.braked());
  EXPECT_FALSE(b.plant.brakes[0]);
  // Disable voltage (category 0): torque off at once, brakes after the same delay.
  b.tick(can::kCwDisableVoltage, 0);
  EXPECT_DOUBLE_EQ(b.plant.last_torque(1), 0.0);
  EXPECT_FALSE(b.drive.braked());
  for (std::uint32_t k = 1; k < engage_ms; ++k)
    b.tick(can::kCwDisableVoltage, 0);
  EXPECT_TRUE(b.drive.braked());
  EXPECT_EQ(b.drive.stats().brake_engagements, 2u);
}

TEST(CanRows, ExactFilesRoundTripAndMerge) {
  sim::Log a(3), p(3);
  for (std::size_t i = 0; i < 3; ++i) {
    a[i].q_ref_rad.setConstant(0.1 * static_cast<double>(i) + 1e-17);
    a[i].tau_command_Nm(2) = -std::nextafter(1.0, 2.0);
    a[i].state = 3;
    a[i].fault_code = 0x21;
    p[i].time_s = 1e-3 * static_cast<double>(i);
    p[i].tool_accel_m_s2 << 1.0 / 3.0, -2.0 / 7.0, 9.81;
    p[i].saturated[4] = true;
  }
  const std::string dir = ::testing::TempDir();
  ASSERT_TRUE(sim::write_rows_exact(dir + "/c.txt", a, sim::RowHalf::kController));
  ASSERT_TRUE(sim::write_rows_exact(dir + "/p.txt", p, sim::RowHalf::kPlant));
  sim::Log a2, p2, m;
  std::string err;
  ASSERT_TRUE(sim::read_rows_exact(dir + "/c.txt", a2, sim::RowHalf::kController, err)) << err;
  ASSERT_TRUE(sim::read_rows_exact(dir + "/p.txt", p2, sim::RowHalf::kPlant, err)) << err;
  EXPECT_FALSE(sim::read_rows_exact(dir + "/p.txt", a2, sim::RowHalf::kController, err));
  ASSERT_TRUE(sim::merge_rows(a2, p2, m, err)) << err;
  ASSERT_EQ(m.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_EQ(m[i].q_ref_rad, a[i].q_ref_rad);  // bit-exact
    EXPECT_EQ(m[i].tau_command_Nm, a[i].tau_command_Nm);
    EXPECT_EQ(m[i].tool_accel_m_s2, p[i].tool_accel_m_s2);
    EXPECT_EQ(m[i].time_s, p[i].time_s);
    EXPECT_TRUE(m[i].saturated[4]);
    EXPECT_EQ(m[i].fault_code, 0x21);
  }
  p2.pop_back();
  EXPECT_FALSE(sim::merge_rows(a2, p2, m, err));
}

namespace {

// Loses cyclic frames (feedback and command) at random, in bursts of `burst` frames.
struct Loss {
  std::mt19937 rng{1};
  double p = 0.0;
  int burst = 1;
  int left = 0;
  static bool drop(void* ctx, const hal::CanFrame& f) {
    auto& l = *static_cast<Loss*>(ctx);
    if (f.id != can::kDriveFeedbackId && f.id != can::kDriveCommandId)
      return false;
    if (l.left > 0) {
      --l.left;
      return true;
    }
    if (std::uniform_real_distribution<double>(0.0, 1.0)(l.rng) < l.p) {
      l.left = l.burst - 1;
      return true;
    }
    return false;
  }
};

}  // namespace

// Frame loss swept over rate and burst length on the rigid plant: torque commands stay finite
// and within their limits every tick; the run completes without a fault while the longest gap
// in the feedback stays within the watchdog's tolerance, and latches the watchdog otherwise.
TEST(CanSession, FrameLossSweep) {
  const auto pts = move(250);
  for (const double p : {0.05, 0.2}) {
    for (const int burst : {1, 10, 60}) {
      hal::MemoryBus bus;
      hal::CanPort* fw_port = bus.open();
      hal::CanPort* drive_port = bus.open();
      Loss loss;
      loss.p = p;
      loss.burst = burst;
      sim::RigidPlant rigid(robot::nominal(), 1);
      rigid.reset(pts.front());
      sim::RigidDrivePlant plant(rigid, robot::nominal());
      sim::DriveNodeConfig dc;
      dc.command_timeout_syncs = 1000;  // the firmware's watchdog is under test here
      sim::DriveNode drive(*drive_port, plant, dc);
      sim::SessionConfig sc;
      sc.settle_s = 0.05;
      sc.after_stop_s = 0.1;
      sc.max_ticks = 450;
      sc.record_rows = false;
      sim::FirmwareSession<float> fw(*fw_port, robot::nominal(), pts, sc, pts.front());
      sim::LockstepCycles cycles;
      // Loss starts once the arm holds (boot and enable need one clean tick).
      for (int k = 0; k < 3; ++k) {
        fw.begin_tick();
        drive.service();
        fw.drain();
        cycles.cycles += 1000;
        fw.finish_tick(cycles);
      }
      bus.set_drop(&Loss::drop, &loss);
      const auto& cfg = fw.controller().config();
      bool within = true;
      bool overspeed = false;  // the arm itself faster than the velocity limit in some tick
      JointVec<double> q_prev = rigid.q();
      while (!fw.done()) {
        fw.begin_tick();
        drive.service();
        fw.drain();
        cycles.cycles += 1000;
        fw.finish_tick(cycles);
        const auto& st = fw.controller().status();
        // The arm's own mean speed over the tick (what an exact encoder measures).
        for (Eigen::Index j = 0; j < 6; ++j) {
          overspeed = overspeed || std::abs(rigid.q()(j) - q_prev(j)) / kTick_s >
                                       static_cast<double>(cfg.max_velocity_rad_s(j));
        }
        q_prev = rigid.q();
        for (Eigen::Index j = 0; j < 6; ++j) {
          const float t = st.torque.command(j);
          within = within && std::isfinite(t) && std::abs(t) <= cfg.torque_limit_Nm(j);
        }
      }
      const auto& st = fw.controller().status();
      const std::uint32_t gap = fw.stats().max_late_run;
      SCOPED_TRACE(::testing::Message()
                   << "loss " << p << ", burst " << burst << ", longest gap " << gap << ", late "
                   << fw.stats().feedback_late << ", encoder glitches " << st.encoder_glitches
                   << ", fault history " << st.fault_history);
      std::printf(
          "loss %.2f burst %2d: longest feedback gap %3u, late %3u, drive held %3u, "
          "fault history 0x%x, completed %d\n",
          p, burst, gap, fw.stats().feedback_late, drive.stats().held_ticks, st.fault_history,
          fw.completed() ? 1 : 0);
      EXPECT_TRUE(within);
      EXPECT_GT(fw.stats().feedback_late, 0u);
      EXPECT_GT(drive.stats().held_ticks, 0u);  // lost commands were held by the drive
      // One outcome per run, from what happened to the arm: the watchdog exactly when the
      // longest gap exceeded its tolerance, the velocity limit exactly when the arm itself ran
      // faster than the limit (stale torques held by the drive through lost commands), no
      // other fault. The true reading after a gap is never taken for an encoder fault
      // (category 0 would drop the arm): the reading that ends a gap sets the position, the
      // next one the speed (beyond the tolerance after JointEncoder::rereference).
      const std::uint32_t expected = (gap > cfg.watchdog_ticks ? bits(Fault::kWatchdog) : 0u) |
                                     (overspeed ? bits(Fault::kVelocityLimit) : 0u);
      EXPECT_EQ(st.fault_history, expected) << "state " << control::to_string(st.state);
      EXPECT_EQ(st.encoder_glitches, 0u);
      if (expected == 0u) {
        EXPECT_TRUE(fw.completed());
      }
    }
  }
}

// run_experiment over the bus against the direct in-process run_experiment on the Simbody
// plant: the same ticks, the same states, and tracking equal up to the wire's 1 µN·m torque
// resolution (the one difference between the two paths).
TEST(CanExperiment, MatchesTheDirectRunWithinTheWireResolution) {
  sim::ExperimentConfig cfg;
  cfg.settle_s = 0.05;
  cfg.after_stop_s = 0.05;
  const auto pts = move(80);
  const sim::ExperimentResult direct = sim::run_experiment(pts, cfg);
  const sim::ExperimentResult bus = sim::run_experiment_over_bus(pts, cfg);
  ASSERT_TRUE(direct.completed) << direct.message;
  ASSERT_TRUE(bus.completed) << bus.message;
  ASSERT_EQ(bus.log.size(), direct.log.size());
  double max_dq = 0.0, max_err = 0.0;
  for (std::size_t i = 0; i < bus.log.size(); ++i) {
    ASSERT_EQ(bus.log[i].state, direct.log[i].state) << "tick " << i;
    ASSERT_EQ(bus.log[i].q_ref_rad, direct.log[i].q_ref_rad) << "tick " << i;
    max_dq =
        std::max(max_dq, (bus.log[i].q_meas_rad - direct.log[i].q_meas_rad).cwiseAbs().maxCoeff());
    max_err = std::max(max_err,
                       (direct.log[i].q_ref_rad - direct.log[i].q_meas_rad).cwiseAbs().maxCoeff());
  }
  EXPECT_GT(max_err, 1e-4);  // the arm does lag the reference...
  EXPECT_LT(max_dq, 1e-5);   // ...and the two paths agree far below that
  EXPECT_EQ(bus.final_status.faults, 0u);
}

// Over the bus too the controller gets its own payload, apart from the plant's: the empty arm
// told 0 kg runs as in-process; told 3 kg, its gravity feedforward carries the 3 kg.
TEST(CanExperiment, CarriesTheControllersPayloadApartFromThePlants) {
  sim::ExperimentConfig cfg;
  cfg.settle_s = 0.05;
  cfg.after_stop_s = 0.05;
  cfg.plant.payload_kg = 0.0;
  cfg.controller_payload = sim::payload_from_mass(0.0);
  const auto pts = move(80);
  const sim::ExperimentResult direct = sim::run_experiment(pts, cfg);
  const sim::ExperimentResult bus = sim::run_experiment_over_bus(pts, cfg);
  ASSERT_TRUE(direct.completed) << direct.message;
  ASSERT_TRUE(bus.completed) << bus.message;
  ASSERT_EQ(bus.log.size(), direct.log.size());
  double max_dq = 0.0;
  for (std::size_t i = 0; i < bus.log.size(); ++i)
    max_dq =
        std::max(max_dq, (bus.log[i].q_meas_rad - direct.log[i].q_meas_rad).cwiseAbs().maxCoeff());
  EXPECT_LT(max_dq, 1e-5);
  sim::ExperimentConfig told3 = cfg;
  told3.controller_payload = sim::payload_from_mass(3.0);
  const sim::ExperimentResult heavy = sim::run_experiment_over_bus(pts, told3);
  ASSERT_TRUE(heavy.completed) << heavy.message;
  const std::size_t k = 20;  // holding, before the motion
  EXPECT_GT(std::abs(heavy.log[k].tau_gravity_Nm(1) - bus.log[k].tau_gravity_Nm(1)), 1.0);
}

TEST(CanExperiment, RefusesIdentifiedParameters) {
  sim::ExperimentConfig cfg;
  cfg.use_model_params = true;
  const sim::ExperimentResult r = sim::run_experiment_over_bus(move(10), cfg);
  EXPECT_FALSE(r.completed);
  EXPECT_NE(r.message.find("not supported"), std::string::npos);
}
