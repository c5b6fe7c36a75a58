// Fault injection over the in-process CAN run (docs/reliability.md, rows "frames lost, late,
// duplicated, reordered", "encoder stuck", "following error", "bus down"): the firmware
// session and the drive node exchange their frames over the in-memory bus through
// sim/fault_bus.hpp, in lockstep, on the rigid plant (the Simbody plant for the blocked
// joint). In every case, every tick:
//   - no torque command is non-finite, above its limit or steps by more than the rate limit
//     (the controller's command and target + offset of every RPDO sent);
//   - the right fault (or none) latches, at the stated tick;
//   - the arm drifts at most 0.01 rad while the category-1 hold runs, before torque off.
// Each scenario prints one line with what it measured (docs/reliability.md quotes them).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "ffdrive/control/setup.hpp"
#include "ffdrive/hal/memory_bus.hpp"
#include "ffdrive/sim/can_nodes.hpp"
#include "ffdrive/sim/can_session.hpp"
#include "ffdrive/sim/fault_bus.hpp"
#include "ffdrive/sim/plant.hpp"
#include "ffdrive/sim/rigid_plant.hpp"

using namespace ffdrive;
using control::Fault;
using control::State;
using sim::FaultPlan;

namespace {

// Under AddressSanitizer (the host-asan Debug tree) a run costs ≈ 8 ms per tick instead of
// 40 µs: there the sweeps keep one value each and the rigid plant one RK4 step per tick, so
// the file stays near a minute; the Release tree runs everything.
#if defined(__SANITIZE_ADDRESS__)
constexpr bool kSanitized = true;
#else
constexpr bool kSanitized = false;
#endif

constexpr std::uint32_t kNever = UINT32_MAX;
constexpr std::size_t kNoJoint = kNumJoints;
constexpr double kMaxHoldDrift_rad = 0.01;  // docs/reliability.md: drift while holding, before off
// A fault latched at speed v is braked by the hold's PD (8 Hz, ζ 0.9): about v/(ζω) ≈ 20 ms of
// travel, 0.02 rad at the move's 0.94 rad/s peak; bound with margin.
constexpr double kMaxStoppingDrift_rad = 0.04;
// An arm already still when the fault latches and held on its encoders, by the firmware or the
// drive's quick stop: docs/reliability.md measures 3.1e-7 rad (hold) and 4.9e-7 rad (brakes).
constexpr double kStillHoldDrift_rad = 1.5e-6;

JointVec<double> start_pose() {
  JointVec<double> q;
  q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  return q;
}

// One smooth move of every joint over 1 s (peak 0.94 rad/s on J6), one point per tick.
std::vector<JointVec<double>> move_points() {
  JointVec<double> dq;
  dq << 0.4, 0.4, -0.3, 0.5, 0.4, 0.6;
  std::vector<JointVec<double>> pts;
  constexpr int kN = 1000;
  for (int k = 0; k < kN; ++k) {
    const double s = 0.5 * (1.0 - std::cos(3.14159265358979323846 * k / (kN - 1)));
    pts.push_back(start_pose() + dq * s);
  }
  return pts;
}

// Timeline of every run: hold 200 ticks, the move from tick ≈ 200 to ≈ 1200 (fastest at
// ≈ 700), then holding.
constexpr std::uint32_t kMidMoveTick = 650;
constexpr std::uint32_t kHoldingTick = 1400;

struct Scenario {
  std::string name;
  FaultPlan drive_tx;  // on the drive's frames (feedback TPDO, EMCY, heartbeat)
  FaultPlan fw_tx;     // on the firmware's frames (SYNC, RPDO, status, ...)
  std::uint32_t bus_down_start = 0, bus_down_ticks = 0;  // the whole bus refuses to send
  std::size_t stuck_joint = kNoJoint;
  std::uint32_t stuck_tick = 0;
  std::size_t locked_joint = kNoJoint;  // Simbody plant with this link blocked
  std::uint32_t ticks = 1800;
  std::uint32_t clear_tick = kNever;  // a client sends clear-fault here, enable one tick later
  std::uint64_t seed = 1;
};

struct Outcome {
  // First tick each fault bit latched (kNever), every bit of control::Fault.
  std::array<std::uint32_t, control::kNumFaultBits> latched_at{};
  std::uint32_t fault_history = 0;
  State final_state = State::kBoot;
  std::uint32_t watchdog_after_last_fresh = kNever;  // ticks from the last fresh frame
  std::uint32_t last_fresh_tick = 0;
  std::uint32_t torque_off_tick = kNever;
  std::uint32_t drive_fault_tick = kNever;  // the drive first in fault (after its service)
  // After torque off the drive's holding brakes hold the arm: the true link angle's largest
  // move from the torque-off tick on (the brakes close 20 ms after it), and from 50 ms after.
  double max_off_drift_rad = 0.0, max_braked_drift_rad = 0.0;
  std::uint32_t brake_engagements = 0;
  double max_hold_drift_rad = 0.0;  // true link angle, from the latch until torque off
  // The hold's drift once the arm has stopped (from 100 ms after the latch until torque off),
  // and the fastest joint's speed at the latch (a fault while moving first has to brake).
  double max_settled_drift_rad = 0.0;
  double speed_at_latch_rad_s = 0.0;
  std::uint32_t hold_start_tick = kNever;
  std::uint16_t controlword_at_first_fault = 0xFFFF;
  double max_tracking_error_rad = 0.0;
  double max_torque_ratio = 0.0;  // |τ| / limit over all ticks, joints (controller)
  double max_rate_ratio = 0.0;    // |Δτ| / rate limit (controller)
  double max_wire_torque_ratio = 0.0, max_wire_rate_ratio = 0.0;  // RPDO target + offset
  // What the drive applied (the command, or its own quick-stop hold), motor side.
  double max_drive_torque_ratio = 0.0, max_drive_rate_ratio = 0.0;
  std::uint32_t non_finite = 0;
  std::uint32_t rpdo_per_tick_errors = 0;
  bool completed = false;
  std::int32_t clear_result = -1, enable_result = -1;  // reply results (−1: none)
  std::uint32_t fault_hold_ticks = 0;
  sim::SessionStats session;
  sim::DriveNodeStats drive;
  bool drive_fault = false;
  sim::FaultCounts drive_faults, fw_faults;
  std::uint64_t idle_steps = 0;

  std::uint32_t first(Fault f) const {
    for (std::size_t b = 0; b < latched_at.size(); ++b) {
      if ((control::bits(f) >> b) == 1u)
        return latched_at[b];
    }
    return kNever;
  }
};

// Records what the firmware sends (the RPDOs for the wire checks) on its way to the faults.
class TapPort final : public hal::CanPort {
 public:
  explicit TapPort(hal::CanPort& inner) : inner_(inner) {}
  hal::CanStatus send(const hal::CanFrame& f) override {
    if (f.id == can::kDriveCommandId) {
      ++rpdos;
      last_rpdo = sim::from_hal(f);
    }
    return inner_.send(f);
  }
  hal::CanStatus receive(hal::CanFrame& f) override { return inner_.receive(f); }
  std::uint32_t rpdos = 0;
  can::Frame last_rpdo;

 private:
  hal::CanPort& inner_;
};

void send_command(hal::CanPort& client, can::CommandCode code, std::uint8_t token) {
  can::Frame f;
  ASSERT_EQ(can::encode(can::Command{code, token, 0}, f), can::Reject::kNone);
  ASSERT_EQ(client.send(sim::to_hal(f)), hal::CanStatus::kOk);
}

Outcome run(const Scenario& sc) {
  Outcome o;
  o.latched_at.fill(kNever);
  const robot::Description& desc = robot::nominal();
  const std::vector<JointVec<double>> points = move_points();
  auto bus = std::make_unique<hal::MemoryBus>();
  hal::CanPort* fw_port = bus->open();
  hal::CanPort* drive_port = bus->open();
  hal::CanPort* client = bus->open();
  sim::FaultyPort fw_faulty(*fw_port, sc.fw_tx, sc.seed * 2654435761u + 1u);
  TapPort fw_tx(fw_faulty);
  sim::FaultyPort drive_tx(*drive_port, sc.drive_tx, sc.seed * 2654435761u + 2u);

  // The plant: rigid (fast) or Simbody (elastic joints, a link that can be blocked).
  sim::PlantConfig pc;
  std::unique_ptr<sim::RigidPlant> rigid;
  std::unique_ptr<sim::Plant> simbody;
  std::unique_ptr<sim::DrivePlant> inner;
  if (sc.locked_joint < kNumJoints) {
    pc.lock_link[sc.locked_joint] = true;
    simbody = std::make_unique<sim::Plant>(pc, desc);
    simbody->reset(start_pose());
    inner = std::make_unique<sim::SimbodyDrivePlant>(*simbody);
  } else {
    rigid = std::make_unique<sim::RigidPlant>(desc, kSanitized ? 1 : 2);
    rigid->reset(start_pose());
    inner = std::make_unique<sim::RigidDrivePlant>(*rigid, desc);
  }
  auto true_q = [&]() -> JointVec<double> {
    return rigid ? rigid->q() : simbody->sensors().q_link_true_rad;
  };
  auto true_qd = [&]() -> JointVec<double> {
    return rigid ? rigid->qd() : simbody->sensors().qd_link_true_rad_s;
  };
  sim::DriveNodeConfig dc;
  dc.record_rows = false;
  dc.tuning = sim::commission_drive(desc, start_pose());  // as the firmware's gains
  sim::FaultyDrivePlant plant(*inner, dc.command_timeout_syncs);
  if (sc.stuck_joint < kNumJoints)
    plant.stick_encoder(sc.stuck_joint, sc.stuck_tick);
  sim::DriveNode drive(drive_tx, plant, dc);

  sim::SessionConfig cfg;
  cfg.method = control::Method::kComplete;
  cfg.scripted = true;
  cfg.settle_s = 0.2;
  cfg.max_ticks = sc.ticks;
  cfg.record_rows = false;
  if (simbody)
    cfg.encoder_zero_counts = pc.encoder_zero_counts;
  auto fw = std::make_unique<sim::FirmwareSession<float>>(fw_tx, desc, points, cfg, start_pose());
  const auto& ccfg = fw->controller().config();
  o.fault_hold_ticks = ccfg.fault_hold_ticks;
  sim::LockstepCycles cycles;

  drive.service();
  fw->drain();
  hal::CanFrame h;
  while (client->receive(h) == hal::CanStatus::kOk) {
  }
  JointVec<float> prev_cmd = JointVec<float>::Zero();
  std::array<std::int64_t, kNumJoints> prev_wire{};
  JointVec<double> prev_applied = JointVec<double>::Zero();
  std::uint32_t faults_prev = 0;
  bool holding_fault = false;
  JointVec<double> q_latch = JointVec<double>::Zero();
  JointVec<double> q_settled = JointVec<double>::Zero();
  JointVec<double> q_off = JointVec<double>::Zero(), q_braked = JointVec<double>::Zero();
  constexpr std::uint32_t kSettleTicks = 100;
  std::uint32_t on_time_prev = 0;

  for (std::uint32_t k = 0; !fw->done(); ++k) {
    fw_faulty.set_tick(k);
    drive_tx.set_tick(k);
    const bool down = sc.bus_down_ticks > 0u && k >= sc.bus_down_start &&
                      k - sc.bus_down_start < sc.bus_down_ticks;
    bus->set_up(!down);
    fw->begin_tick();
    fw_faulty.pump();
    plant.set_due(k);  // the arm's time runs on whether or not the drive sees a SYNC
    drive.service();
    if (drive.fault() && o.drive_fault_tick == kNever)
      o.drive_fault_tick = k;
    plant.catch_up();
    drive_tx.pump();
    if (k == sc.clear_tick)
      send_command(*client, can::CommandCode::kClearFault, 1);
    if (sc.clear_tick != kNever && k == sc.clear_tick + 1)
      send_command(*client, can::CommandCode::kEnable, 2);
    fw->drain();
    const std::uint32_t rpdos_before = fw_tx.rpdos;
    fw->finish_tick(cycles);
    cycles.cycles += 1000;
    while (client->receive(h) == hal::CanStatus::kOk) {
      can::Reply r;
      if (h.id == can::kFwReplyId && can::decode(sim::from_hal(h), r) == can::Reject::kNone) {
        if (r.token == 1)
          o.clear_result = r.result;
        if (r.token == 2)
          o.enable_result = r.result;
      }
    }

    // ---- the checks of every tick ----
    const auto& st = fw->controller().status();
    if (fw->stats().feedback_on_time != on_time_prev) {
      on_time_prev = fw->stats().feedback_on_time;
      o.last_fresh_tick = k;
    }
    for (Eigen::Index j = 0; j < 6; ++j) {
      const float c = st.torque.command(j);
      if (!std::isfinite(c)) {
        ++o.non_finite;
        continue;
      }
      o.max_torque_ratio =
          std::max(o.max_torque_ratio, std::fabs(static_cast<double>(c)) /
                                           static_cast<double>(ccfg.torque_limit_Nm(j)));
      o.max_rate_ratio = std::max(o.max_rate_ratio,
                                  std::fabs(static_cast<double>(c - prev_cmd(j))) /
                                      static_cast<double>(ccfg.torque_rate_limit_Nm_per_tick(j)));
      if (st.state == State::kTracking)
        o.max_tracking_error_rad =
            std::max(o.max_tracking_error_rad, std::fabs(static_cast<double>(st.error_rad(j))));
    }
    prev_cmd = st.torque.command;
    if (fw_tx.rpdos != rpdos_before + 1u)
      ++o.rpdo_per_tick_errors;
    can::DriveCommand dcmd;
    if (can::decode(fw_tx.last_rpdo, dcmd) == can::Reject::kNone) {
      for (std::size_t j = 0; j < kNumJoints; ++j) {
        const auto i = static_cast<Eigen::Index>(j);
        const std::int64_t total =
            static_cast<std::int64_t>(dcmd.target_torque_uNm[j]) + dcmd.torque_offset_uNm[j];
        const double gear = static_cast<double>(ccfg.gear_ratio(i));
        const double lim_uNm = static_cast<double>(ccfg.torque_limit_Nm(i)) / gear * 1e6;
        const double rate_uNm =
            static_cast<double>(ccfg.torque_rate_limit_Nm_per_tick(i)) / gear * 1e6;
        // One µN·m of rounding per field on the wire.
        o.max_wire_torque_ratio = std::max(o.max_wire_torque_ratio,
                                           (std::fabs(static_cast<double>(total)) - 2) / lim_uNm);
        o.max_wire_rate_ratio =
            std::max(o.max_wire_rate_ratio,
                     (std::fabs(static_cast<double>(total - prev_wire[j])) - 4) / rate_uNm);
        prev_wire[j] = total;
      }
    } else {
      ++o.rpdo_per_tick_errors;
    }
    {
      const JointVec<double>& applied = drive.applied_motor_torque_Nm();
      // Torque removal by a stop — the drive's own command timeout, "disable voltage" (the
      // firmware's category 0), or once the holding brakes have closed — is the one step the
      // rate limit does not cover.
      const bool drive_torque_off = applied.isZero(0.0);
      for (Eigen::Index j = 0; j < 6 && !drive_torque_off; ++j) {
        const double gear = static_cast<double>(ccfg.gear_ratio(j));
        const double lim = static_cast<double>(ccfg.torque_limit_Nm(j)) / gear;
        const double rate = static_cast<double>(ccfg.torque_rate_limit_Nm_per_tick(j)) / gear;
        // One µN·m of rounding per field on the wire, as above.
        o.max_drive_torque_ratio =
            std::max(o.max_drive_torque_ratio, (std::fabs(applied(j)) - 2e-6) / lim);
        o.max_drive_rate_ratio = std::max(o.max_drive_rate_ratio,
                                          (std::fabs(applied(j) - prev_applied(j)) - 4e-6) / rate);
      }
      prev_applied = applied;
    }
    const std::uint32_t newly = st.faults & ~faults_prev;
    if (faults_prev == 0u && newly != 0u && o.controlword_at_first_fault == 0xFFFF)
      o.controlword_at_first_fault = dcmd.controlword;
    for (std::size_t b = 0; b < o.latched_at.size(); ++b) {
      if (((newly >> b) & 1u) != 0u && o.latched_at[b] == kNever)
        o.latched_at[b] = k;
    }
    if ((newly & control::bits(Fault::kWatchdog)) != 0u && o.watchdog_after_last_fresh == kNever)
      o.watchdog_after_last_fresh = k - o.last_fresh_tick;
    faults_prev = st.faults;
    if (st.state == State::kFault && !st.fault_torque_off) {
      if (!holding_fault) {
        holding_fault = true;
        q_latch = true_q();
        if (o.hold_start_tick == kNever) {
          o.hold_start_tick = k;
          o.speed_at_latch_rad_s = true_qd().cwiseAbs().maxCoeff();
        }
      }
      o.max_hold_drift_rad =
          std::max(o.max_hold_drift_rad, (true_q() - q_latch).cwiseAbs().maxCoeff());
      if (k == o.hold_start_tick + kSettleTicks)
        q_settled = true_q();
      if (k >= o.hold_start_tick + kSettleTicks)
        o.max_settled_drift_rad =
            std::max(o.max_settled_drift_rad, (true_q() - q_settled).cwiseAbs().maxCoeff());
    } else {
      holding_fault = false;
    }
    if (st.fault_torque_off && o.torque_off_tick == kNever) {
      o.torque_off_tick = k;
      q_off = true_q();
    }
    if (o.torque_off_tick != kNever) {
      o.max_off_drift_rad = std::max(o.max_off_drift_rad, (true_q() - q_off).cwiseAbs().maxCoeff());
      if (k == o.torque_off_tick + 50)
        q_braked = true_q();
      if (k >= o.torque_off_tick + 50)
        o.max_braked_drift_rad =
            std::max(o.max_braked_drift_rad, (true_q() - q_braked).cwiseAbs().maxCoeff());
    }
  }
  o.brake_engagements = drive.stats().brake_engagements;
  fw->send_stop();
  drive.service();
  const auto& st = fw->controller().status();
  o.fault_history = st.fault_history;
  o.final_state = st.state;
  o.completed = fw->completed();
  o.session = fw->stats();
  o.drive = drive.stats();
  o.drive_fault = drive.fault();
  o.drive_faults = drive_tx.counts();
  o.fw_faults = fw_faulty.counts();
  o.idle_steps = plant.idle_steps();
  std::printf(
      "[fault] %-30s faults 0x%03x state %-8s done %d | wd after last frame %s | hold drift "
      "%.2e rad (settled %.2e, speed at latch %.2f rad/s) | max |tau|/lim %.3f |dtau|/rate %.3f "
      "(wire %.3f %.3f, drive %.3f %.3f, quick stops %u) | track err %.2e rad | "
      "lost %u/%u delayed %u dup %u reord %u | fb late %u stale %u seq lost %u dup %u old %u | "
      "drive held %u stale %u timeouts %u | first latch tick %d\n",
      sc.name.c_str(), o.fault_history, control::to_string(o.final_state), o.completed ? 1 : 0,
      o.watchdog_after_last_fresh == kNever ? "-"
                                            : std::to_string(o.watchdog_after_last_fresh).c_str(),
      o.max_hold_drift_rad, o.max_settled_drift_rad, o.speed_at_latch_rad_s, o.max_torque_ratio,
      o.max_rate_ratio, o.max_wire_torque_ratio, o.max_wire_rate_ratio, o.max_drive_torque_ratio,
      o.max_drive_rate_ratio, o.drive.quick_stops, o.max_tracking_error_rad,
      o.drive_faults.lost + o.fw_faults.lost, o.drive_faults.frames + o.fw_faults.frames,
      o.drive_faults.delayed + o.fw_faults.delayed,
      o.drive_faults.duplicated + o.fw_faults.duplicated,
      o.drive_faults.reordered + o.fw_faults.reordered, o.session.feedback_late,
      o.session.stale_feedback, o.session.feedback_seq.lost, o.session.feedback_seq.duplicates,
      o.session.feedback_seq.old, o.drive.held_ticks, o.drive.stale_commands, o.drive.timeouts,
      o.hold_start_tick == kNever ? -1 : static_cast<int>(o.hold_start_tick));
  return o;
}

// The checks every scenario must pass, whatever was injected.
void expect_safe(const Outcome& o) {
  EXPECT_EQ(o.non_finite, 0u);
  EXPECT_LE(o.max_torque_ratio, 1.0 + 1e-6);
  EXPECT_LE(o.max_rate_ratio, 1.0 + 1e-5);
  EXPECT_LE(o.max_wire_torque_ratio, 1.0 + 1e-6);
  EXPECT_LE(o.max_wire_rate_ratio, 1.0 + 1e-5);
  EXPECT_LE(o.max_drive_torque_ratio, 1.0 + 1e-6);
  EXPECT_LE(o.max_drive_rate_ratio, 1.0 + 1e-5);
  EXPECT_EQ(o.drive.quick_stop_saturated, 0u);
  EXPECT_EQ(o.rpdo_per_tick_errors, 0u) << "one valid RPDO per tick";
  if (o.speed_at_latch_rad_s <= 0.05) {
    EXPECT_LE(o.max_hold_drift_rad, kMaxHoldDrift_rad) << "holding still when the fault came";
  } else {
    // Latched while moving (up to 0.94 rad/s): the hold first brakes the arm (its stopping
    // distance), then holds it within the bound.
    EXPECT_LE(o.max_hold_drift_rad, kMaxStoppingDrift_rad);
    EXPECT_LE(o.max_settled_drift_rad, kMaxHoldDrift_rad);
  }
}

// Feedback lost while the arm moves and not back within the hold: the firmware cannot brake an
// arm it cannot see (its estimate stops at the latch; an open-loop damping estimate once drifted
// 0.87 rad, coasting alone 0.21 rad). It asks the drive for a quick stop (controlword 0x0002):
// the drive brakes and holds on its own motor encoders, so the blind hold meets the same bounds
// as a seeing one, and the drive's own torque the same limits.
void expect_safe_blind(const Outcome& o) {
  expect_safe(o);
  EXPECT_GE(o.drive.quick_stops, 1u) << "the firmware handed the hold to the drive";
  EXPECT_GT(o.drive.quick_stop_ticks, 0u);
  std::printf(
      "[fault] blind hold of a moving arm (drive quick stop): drift %.3f rad, settled "
      "%.2e rad\n",
      o.max_hold_drift_rad, o.max_settled_drift_rad);
}

void expect_no_fault(const Outcome& o) {
  EXPECT_EQ(o.fault_history, 0u);
  EXPECT_EQ(o.drive.quick_stops, 0u);
  EXPECT_EQ(o.drive.slew_limited, 0u) << "the firmware's commands never need the drive's limit";
  EXPECT_TRUE(o.completed);
  EXPECT_LE(o.session.max_late_run, 20u);
}

FaultPlan feedback_plan() {
  FaultPlan p;
  p.only_id = can::kDriveFeedbackId;
  return p;
}

}  // namespace

TEST(FaultInjection, Baseline) {
  if (kSanitized)
    GTEST_SKIP() << "Release tree only (the loss sweep covers it under ASan)";
  Scenario sc;
  sc.name = "baseline";
  const Outcome o = run(sc);
  expect_safe(o);
  expect_no_fault(o);
  EXPECT_EQ(o.session.feedback_late, 0u);
}

// Stated timing: the watchdog latches T_wd + 1 ticks after the last fresh feedback.
void expect_watchdog_timing(const Outcome& o, std::uint32_t watchdog_ticks) {
  EXPECT_NE(o.fault_history & control::bits(Fault::kWatchdog), 0u);
  EXPECT_EQ(o.watchdog_after_last_fresh, watchdog_ticks + 1u);
}

constexpr std::uint32_t kWatchdogTicks = 20;  // ControllerConfig::watchdog_ticks (default)

// ---- frames lost: random loss 0–20 % on each direction and on every frame ----

TEST(FaultInjection, RandomFeedbackLossUpToTwentyPercentIsCoasted) {
  for (double p :
       kSanitized ? std::vector<double>{0.20} : std::vector<double>{0.01, 0.05, 0.10, 0.20}) {
    Scenario sc;
    sc.name = "feedback loss " + std::to_string(static_cast<int>(p * 100)) + " %";
    sc.drive_tx = feedback_plan();
    sc.drive_tx.loss_probability = p;
    sc.seed = 11;
    const Outcome o = run(sc);
    expect_safe(o);
    expect_no_fault(o);
    EXPECT_GT(o.drive_faults.lost, 0u);
    EXPECT_EQ(o.session.feedback_late, o.drive_faults.lost) << "every lost frame is a late tick";
    // The drive's sequence counter shows each loss (a frame lost at the very end shows no gap).
    EXPECT_GE(o.session.feedback_seq.lost + 2u, o.drive_faults.lost);
    EXPECT_LE(o.session.feedback_seq.lost, o.drive_faults.lost);
  }
}

TEST(FaultInjection, RandomCommandLossUpToTwentyPercentIsHeldByTheDrive) {
  if (kSanitized)
    GTEST_SKIP() << "Release tree only (cost under ASan)";
  for (double p : kSanitized ? std::vector<double>{0.20} : std::vector<double>{0.05, 0.20}) {
    Scenario sc;
    sc.name = "RPDO loss " + std::to_string(static_cast<int>(p * 100)) + " %";
    sc.fw_tx.only_id = can::kDriveCommandId;
    sc.fw_tx.loss_probability = p;
    sc.seed = 12;
    const Outcome o = run(sc);
    expect_safe(o);
    expect_no_fault(o);
    EXPECT_GT(o.fw_faults.lost, 0u);
    EXPECT_EQ(o.drive.timeouts, 0u);
    EXPECT_LE(o.drive.held_ticks, o.fw_faults.lost);
    EXPECT_GE(o.drive.held_ticks + 2u, o.fw_faults.lost);
    EXPECT_GE(o.drive.command_seq.lost + 2u, o.fw_faults.lost);
  }
}

TEST(FaultInjection, TenPercentLossOfEveryFrameBothWays) {
  if (kSanitized)
    GTEST_SKIP() << "Release tree only (cost under ASan)";
  Scenario sc;
  sc.name = "all frames loss 10 %";
  sc.drive_tx.loss_probability = 0.10;
  sc.fw_tx.loss_probability = 0.10;
  sc.seed = 13;
  const Outcome o = run(sc);
  expect_safe(o);
  expect_no_fault(o);
  EXPECT_GT(o.session.feedback_late, o.drive_faults.lost) << "a lost SYNC is a late tick too";
}

// ---- loss bursts 1–50 ticks: coasted up to T_wd, the watchdog at T_wd + 1 ----

TEST(FaultInjection, FeedbackBurstsDuringMotion) {
  for (std::uint32_t burst : kSanitized
                                 ? std::vector<std::uint32_t>{20u, 21u}
                                 : std::vector<std::uint32_t>{1u, 5u, 10u, 20u, 21u, 30u, 50u}) {
    Scenario sc;
    sc.name = "feedback burst " + std::to_string(burst) + " ticks";
    sc.drive_tx = feedback_plan();
    sc.drive_tx.burst_start_tick = kMidMoveTick;
    sc.drive_tx.burst_ticks = burst;
    const Outcome o = run(sc);
    expect_safe(o);
    if (burst <= kWatchdogTicks) {
      expect_no_fault(o);
      EXPECT_EQ(o.session.max_late_run, burst);
    } else {
      expect_watchdog_timing(o, kWatchdogTicks);
      EXPECT_EQ(o.first(Fault::kWatchdog), kMidMoveTick + kWatchdogTicks);
      EXPECT_EQ(o.fault_history, control::bits(Fault::kWatchdog)) << "no other fault";
      // The link came back before the hold ended: torque stays on, the fault stays latched.
      EXPECT_EQ(o.torque_off_tick, kNever);
      EXPECT_EQ(o.final_state, State::kFault);
    }
  }
}

TEST(FaultInjection, WatchdogFaultClearsOnlyByCommandOnceFeedbackIsBack) {
  if (kSanitized)
    GTEST_SKIP() << "Release tree only (cost under ASan)";
  Scenario sc;
  sc.name = "burst 30, clear, enable";
  sc.drive_tx = feedback_plan();
  sc.drive_tx.burst_start_tick = kMidMoveTick;
  sc.drive_tx.burst_ticks = 30;
  sc.clear_tick = kMidMoveTick + 200;
  const Outcome o = run(sc);
  expect_safe(o);
  expect_watchdog_timing(o, kWatchdogTicks);
  EXPECT_EQ(o.clear_result, 0) << "clear accepted once the feedback is back";
  EXPECT_EQ(o.enable_result, 0);
  EXPECT_EQ(o.final_state, State::kHolding);
}

TEST(FaultInjection, ClearFaultIsRefusedWhileFeedbackIsStillMissing) {
  if (kSanitized)
    GTEST_SKIP() << "Release tree only (cost under ASan)";
  Scenario sc;
  sc.name = "burst 300, clear during it";
  sc.drive_tx = feedback_plan();
  sc.drive_tx.burst_start_tick = kMidMoveTick;
  sc.drive_tx.burst_ticks = 300;
  sc.clear_tick = kMidMoveTick + 100;
  const Outcome o = run(sc);
  expect_safe_blind(o);
  expect_watchdog_timing(o, kWatchdogTicks);
  EXPECT_EQ(o.clear_result, static_cast<int>(control::Refusal::kCauseActive));
  EXPECT_EQ(o.final_state, State::kFault);
}

// docs/reliability.md: commands stop while the arm holds: cat. 1 hold with G(q) + damping,
// drift at most 0.01 rad, torque off after the hold time if the cause persists.
TEST(FaultInjection, FeedbackLostForGoodWhileHoldingHoldsThenRemovesTorque) {
  if (kSanitized)
    GTEST_SKIP() << "Release tree only (cost under ASan)";
  Scenario sc;
  sc.name = "feedback lost while holding";
  sc.drive_tx = feedback_plan();
  sc.drive_tx.burst_start_tick = kHoldingTick;
  sc.drive_tx.burst_ticks = 1000;
  sc.ticks = 2100;
  const Outcome o = run(sc);
  expect_safe(o);
  expect_watchdog_timing(o, kWatchdogTicks);
  EXPECT_LE(o.speed_at_latch_rad_s, 0.05);
  ASSERT_NE(o.torque_off_tick, kNever);
  const std::uint32_t held = o.torque_off_tick - o.first(Fault::kWatchdog);
  EXPECT_EQ(held, o.fault_hold_ticks) << "torque off fault_hold_ticks after the latch";
  // Still when the feedback went: the drive's quick stop holds it (docs/reliability.md:
  // 3.1e-7 rad), asserted with a margin of 3 for the other trees' rounding, not the 0.01 rad
  // a moving arm's hold is allowed.
  EXPECT_LE(o.max_hold_drift_rad, kStillHoldDrift_rad);
  // "Shutdown": the drive holds the torque while its brakes close, then they hold the arm
  // (4.9e-7 rad measured).
  EXPECT_EQ(o.brake_engagements, 1u);
  EXPECT_LE(o.max_off_drift_rad, kStillHoldDrift_rad);
  std::printf(
      "[fault] hold: %u ticks from the latch to torque off, drift %.2e rad; after torque "
      "off (brakes) %.2e rad\n",
      held, o.max_hold_drift_rad, o.max_off_drift_rad);
}

// ---- late frames: 0–5 ms of delay ----

TEST(FaultInjection, ConstantFeedbackDelayIsStaleAndTripsTheWatchdog) {
  for (std::uint32_t d : kSanitized ? std::vector<std::uint32_t>{1u}
                                    : std::vector<std::uint32_t>{0u, 1u, 2u, 3u, 4u, 5u}) {
    Scenario sc;
    sc.name = "feedback delay " + std::to_string(d) + " ms";
    sc.drive_tx = feedback_plan();
    sc.drive_tx.delay_start_tick = kMidMoveTick;
    sc.drive_tx.delay_ticks = d;
    const Outcome o = run(sc);
    if (d == 0u) {
      expect_safe(o);
    } else {
      expect_safe_blind(o);
    }
    if (d == 0u) {
      expect_no_fault(o);
      continue;
    }
    // Feedback for an older SYNC is never fed to the tick: the watchdog is the reaction.
    expect_watchdog_timing(o, kWatchdogTicks);
    EXPECT_EQ(o.fault_history, control::bits(Fault::kWatchdog));
    EXPECT_GT(o.session.stale_feedback, 0u);
    ASSERT_NE(o.torque_off_tick, kNever) << "the cause persists: torque off after the hold";
  }
}

TEST(FaultInjection, RandomlyDelayedFeedbackIsDiscardedAndCoasted) {
  for (std::uint32_t d :
       kSanitized ? std::vector<std::uint32_t>{3u} : std::vector<std::uint32_t>{1u, 3u, 5u}) {
    Scenario sc;
    sc.name = "30 % of feedback " + std::to_string(d) + " ms late";
    sc.drive_tx = feedback_plan();
    sc.drive_tx.delay_ticks = d;
    sc.drive_tx.delay_probability = 0.3;
    sc.seed = 21;
    const Outcome o = run(sc);
    expect_safe(o);
    expect_no_fault(o);
    EXPECT_GT(o.drive_faults.delayed, 0u);
    EXPECT_EQ(o.session.feedback_late, o.drive_faults.delayed);
    EXPECT_GE(o.session.stale_feedback + d, o.drive_faults.delayed);
  }
}

// ---- duplicates and reordering ----

TEST(FaultInjection, DuplicatedFramesAreNeverFedTwice) {
  Scenario sc;
  sc.name = "every feedback and RPDO twice";
  sc.drive_tx = feedback_plan();
  sc.drive_tx.duplicate_probability = 1.0;
  sc.fw_tx.only_id = can::kDriveCommandId;
  sc.fw_tx.duplicate_probability = 1.0;
  const Outcome o = run(sc);
  expect_safe(o);
  expect_no_fault(o);
  EXPECT_EQ(o.session.stale_feedback, o.drive_faults.duplicated);
  EXPECT_EQ(o.session.feedback_seq.duplicates, o.drive_faults.duplicated);
  EXPECT_GE(o.drive.stale_commands + 1u, o.fw_faults.duplicated);
  EXPECT_GE(o.drive.command_seq.duplicates + 1u, o.fw_faults.duplicated);
}

TEST(FaultInjection, ReorderedFramesAreCoasted) {
  if (kSanitized)
    GTEST_SKIP() << "Release tree only (cost under ASan)";
  Scenario sc;
  sc.name = "10 % reordered both ways";
  sc.drive_tx.reorder_probability = 0.1;
  sc.fw_tx.reorder_probability = 0.1;
  sc.seed = 31;
  const Outcome o = run(sc);
  expect_safe(o);
  expect_no_fault(o);
  EXPECT_GT(o.drive_faults.reordered + o.fw_faults.reordered, 0u);
  EXPECT_GT(o.session.feedback_seq.old + o.drive.command_seq.old, 0u)
      << "the sequence counters see the reordering";
}

// ---- the bus going down ----

TEST(FaultInjection, BusDownTripsTheWatchdogAndTheFaultStaysLatched) {
  if (kSanitized)
    GTEST_SKIP() << "Release tree only (cost under ASan)";
  Scenario sc;
  sc.name = "bus down 50 ms while holding";
  sc.bus_down_start = kHoldingTick;
  sc.bus_down_ticks = 50;
  const Outcome o = run(sc);
  expect_safe(o);
  expect_watchdog_timing(o, kWatchdogTicks);
  EXPECT_GT(o.session.send_failures, 0u) << "the session counts every refused send";
  EXPECT_EQ(o.final_state, State::kFault);
  EXPECT_EQ(o.torque_off_tick, kNever);
}

// ---- the plant's own faults ----

TEST(FaultInjection, StuckEncoderOnAMovingJointLatchesWithinTwoTicksAndCutsTorque) {
  Scenario sc;
  sc.name = "J6 encoder stuck while moving";
  sc.stuck_joint = 5;
  sc.stuck_tick = kMidMoveTick;
  const Outcome o = run(sc);
  expect_safe(o);
  const std::uint32_t at = o.first(Fault::kEncoderInvalid);
  ASSERT_NE(at, kNever);
  // The first repeated value is read at kMidMoveTick (a plausible stop), the second latches.
  EXPECT_EQ(at, kMidMoveTick + 1u);
  EXPECT_EQ(o.fault_history, control::bits(Fault::kEncoderInvalid)) << "that fault alone";
  EXPECT_EQ(o.controlword_at_first_fault, can::kCwDisableVoltage)
      << "category 0: power off at once (disable voltage), the brakes close on their own";
  // Torque off at once; the arm moves until the brakes have closed (20 ms), then stays.
  EXPECT_EQ(o.brake_engagements, 1u);
  // docs/reliability.md: 0.014 rad until the brakes have closed; bound with 40 % margin.
  EXPECT_LE(o.max_off_drift_rad, 0.02);
  EXPECT_LE(o.max_braked_drift_rad, 1e-6);
  std::printf(
      "[fault] stuck encoder flagged %u tick(s) after the first repeated reading; "
      "moved %.2e rad until the brakes closed, %.1e after\n",
      at - kMidMoveTick + 1u, o.max_off_drift_rad, o.max_braked_drift_rad);
}

TEST(FaultInjection, BlockedJointLatchesTheFollowingError) {
  if (kSanitized)
    GTEST_SKIP() << "Release tree only (cost under ASan)";
  Scenario sc;
  sc.name = "J2 link blocked (Simbody)";
  sc.locked_joint = 1;
  sc.ticks = 1200;
  const Outcome o = run(sc);
  expect_safe(o);
  EXPECT_EQ(o.fault_history, control::bits(Fault::kFollowingError)) << "that fault alone";
  EXPECT_EQ(o.first(Fault::kFollowingError), o.hold_start_tick);
  EXPECT_FALSE(o.completed);
}

// While feedback is missing the controller extrapolates each encoder with its last step — for
// the T_wd ticks it coasts through. It once went on extrapolating after the watchdog had
// latched, so the category-1 hold's PD acted on a position that ran away at the speed of the
// latch and drove the real arm 3.1 rad the other way. The estimate now stops at the latch.
TEST(FaultInjection, PositionEstimateStopsExtrapolatingOnceTheWatchdogLatched) {
  if (kSanitized)
    GTEST_SKIP() << "Release tree only (cost under ASan)";
  Scenario sc;
  sc.name = "feedback lost for good, moving";
  sc.drive_tx = feedback_plan();
  sc.drive_tx.burst_start_tick = kMidMoveTick;
  sc.drive_tx.burst_ticks = 10000;
  sc.ticks = kMidMoveTick + 200;
  const Outcome o = run(sc);
  expect_watchdog_timing(o, kWatchdogTicks);
  expect_safe_blind(o);
}

// RPDO burst longer than the drive's command timeout (10 SYNCs) while holding: the drive removes
// torque and latches its fault (statusword bit 3, cleared only by controlword 0x0080). The
// firmware must notice — a fault of its own within a few ticks of the drive's fault bit — and
// the arm must not be left unheld while the firmware believes it is holding.
TEST(FaultInjection, DriveCommandTimeoutIsNoticedByTheFirmware) {
  if (kSanitized)
    GTEST_SKIP() << "Release tree only (cost under ASan)";
  Scenario sc;
  sc.name = "RPDO burst 15 while holding";
  sc.fw_tx.only_id = can::kDriveCommandId;
  sc.fw_tx.burst_start_tick = kHoldingTick;
  sc.fw_tx.burst_ticks = 15;
  sc.ticks = kHoldingTick + 300;
  const Outcome o = run(sc);
  expect_safe(o);
  EXPECT_GE(o.drive.timeouts, 1u) << "the drive timed out and removed torque";
  EXPECT_NE(o.hold_start_tick, kNever)
      << "the firmware latched no fault although the drive removed torque (can_session.hpp "
         "handle(): the feedback statusword, with the drive's kFault bit, is never looked at)";
  EXPECT_LE(o.hold_start_tick, kHoldingTick + 15u);
  // The feedback that first carries the drive's fault bit is read in the tick the drive
  // reported it: kDriveFault latches there, alone.
  ASSERT_NE(o.drive_fault_tick, kNever);
  EXPECT_EQ(o.first(Fault::kDriveFault), o.drive_fault_tick);
  EXPECT_EQ(o.hold_start_tick, o.drive_fault_tick);
  EXPECT_EQ(o.fault_history, control::bits(Fault::kDriveFault)) << "that fault alone";
  // docs/reliability.md: drift 5.2e-4 rad once the drive holds again; bound with margin 2.
  EXPECT_LE(o.max_hold_drift_rad, 1e-3);
  std::printf("[fault] drive fault at tick %u (RPDOs lost from %u), kDriveFault latched %u\n",
              o.drive_fault_tick, kHoldingTick, o.first(Fault::kDriveFault));
}
