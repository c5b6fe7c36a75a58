#pragma once
// The firmware session (sim/can_session.hpp) on a capturing port, for the session and command
// harnesses: one entry point per received frame (FirmwareSession::handle) plus the tick in
// three calls. The arm is not simulated: the harness makes up the drive's feedback.

#include <memory>
#include <vector>

#include "ffdrive/can/codec.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/sim/can_session.hpp"
#include "ffdrive/sim/rigid_plant.hpp"
#include "fuzz_common.hpp"

namespace ffdrive::fuzz {

// Records every frame the session sends; nothing is ever received through it (the harness
// calls handle() itself).
class CapturePort final : public hal::CanPort {
 public:
  hal::CanStatus send(const hal::CanFrame& f) override {
    sent.push_back(sim::from_hal(f));
    return hal::CanStatus::kOk;
  }
  hal::CanStatus receive(hal::CanFrame&) override { return hal::CanStatus::kWouldBlock; }
  std::vector<can::Frame> sent;
};

inline JointVec<double> rig_pose() {
  JointVec<double> q;
  q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  return q;
}

// A short smooth move from the pose (inside Table 1, far below v_max·T per point).
inline std::vector<JointVec<double>> rig_points() {
  std::vector<JointVec<double>> pts;
  for (int k = 0; k < 40; ++k) {
    const double s = 0.5 * (1.0 - std::cos(3.14159265358979323846 * k / 39.0));
    pts.push_back(rig_pose() + JointVec<double>::Constant(0.02 * s));
  }
  return pts;
}

struct SessionRig {
  using S = float;  // the M4F variant, as on the bus
  CapturePort port;
  std::unique_ptr<sim::FirmwareSession<S>> session;
  sim::LockstepCycles cycles;
  std::array<std::uint32_t, kNumJoints> base_counts{};
  std::uint8_t sync = 0;  // the counter of the SYNC of the tick in progress
  std::uint16_t fb_seq = 0;
  // Previous RPDO's motor torque per joint (µN·m, target + offset), for the slew check.
  std::array<std::int64_t, kNumJoints> prev_total_uNm{};
  std::size_t rpdos = 0;

  explicit SessionRig(bool auto_enable) {
    sim::SessionConfig sc;
    sc.scripted = false;
    sc.auto_enable = auto_enable;
    sc.record_rows = false;
    sc.method = control::Method::kComplete;
    session = std::make_unique<sim::FirmwareSession<S>>(port, robot::nominal(), rig_points(), sc,
                                                        rig_pose());
    sim::RigidPlant plant(robot::nominal(), 1);
    plant.reset(rig_pose());
    base_counts = plant.encoder_raw();
    port.sent.clear();
  }

  const control::ControllerConfig<S>& config() const { return session->controller().config(); }

  // SYNC of a new tick; remembers its counter.
  void begin() {
    const std::size_t from = port.sent.size();
    session->begin_tick();
    FUZZ_CHECK(port.sent.size() == from + 1);
    can::Sync s;
    FUZZ_CHECK(can::decode(port.sent.back(), s) == can::Reject::kNone);
    FUZZ_CHECK(s.counter == can::next_sync_counter(sync));
    sync = s.counter;
  }

  can::Frame feedback(const std::array<std::uint32_t, kNumJoints>& counts, std::uint8_t counter) {
    can::DriveFeedback fb;
    fb.seq = fb_seq++;
    fb.sync_counter = counter;
    fb.statusword = can::sw::kOperationEnabled;
    fb.position_counts = counts;
    can::Frame f;
    FUZZ_CHECK(can::encode(fb, f) == can::Reject::kNone);
    return f;
  }

  // The controller's tick and the checks on everything the session sent in it.
  void finish() {
    const std::size_t from = port.sent.size();
    session->finish_tick(cycles);
    cycles.cycles += 1000;
    check_tick(from);
  }

  void check_tick(std::size_t from) {
    const auto& cfg = config();
    const auto& st = session->controller().status();
    // The controller's own command: finite, inside the limit, slewed.
    FUZZ_CHECK(all_finite(st.torque.command));
    FUZZ_CHECK(all_finite(st.torque.pd) && all_finite(st.torque.feedforward));
    FUZZ_CHECK(all_finite(st.q_ref_rad) && all_finite(st.qd_ref_rad_s) &&
               all_finite(st.qdd_ref_rad_s2));
    for (Eigen::Index j = 0; j < 6; ++j)
      FUZZ_CHECK(std::fabs(st.torque.command(j)) <= cfg.torque_limit_Nm(j) * 1.000001f);
    // Exactly one RPDO per tick, valid, and on the wire inside the limit and the slew.
    std::size_t n_rpdo = 0;
    for (std::size_t i = from; i < port.sent.size(); ++i) {
      const can::Frame& f = port.sent[i];
      check_outgoing(f);
      if (f.id != can::kDriveCommandId)
        continue;
      ++n_rpdo;
      can::DriveCommand c;
      FUZZ_CHECK(can::decode(f, c) == can::Reject::kNone);
      FUZZ_CHECK(c.sync_counter == sync);
      for (std::size_t j = 0; j < kNumJoints; ++j) {
        const auto i6 = static_cast<Eigen::Index>(j);
        const std::int64_t total =
            static_cast<std::int64_t>(c.target_torque_uNm[j]) + c.torque_offset_uNm[j];
        const double gear = static_cast<double>(cfg.gear_ratio(i6));
        const double limit_uNm = static_cast<double>(cfg.torque_limit_Nm(i6)) / gear * 1e6;
        const double rate_uNm =
            static_cast<double>(cfg.torque_rate_limit_Nm_per_tick(i6)) / gear * 1e6;
        FUZZ_CHECK(std::fabs(static_cast<double>(total)) <= limit_uNm * 1.000001 + 2.0);
        FUZZ_CHECK(std::fabs(static_cast<double>(total - prev_total_uNm[j])) <=
                   rate_uNm * 1.000001 + 3.0);
        prev_total_uNm[j] = total;
      }
    }
    FUZZ_CHECK(n_rpdo == 1);
    ++rpdos;
  }

  // Whatever the session sends is a valid frame of its type.
  static void check_outgoing(const can::Frame& f) {
    switch (f.id) {
      case can::kSyncId: {
        can::Sync m;
        FUZZ_CHECK(can::decode(f, m) == can::Reject::kNone);
        break;
      }
      case can::kDriveCommandId: {
        can::DriveCommand m;
        FUZZ_CHECK(can::decode(f, m) == can::Reject::kNone);
        break;
      }
      case can::kFwStatusId: {
        can::FwStatus m;
        FUZZ_CHECK(can::decode(f, m) == can::Reject::kNone);
        break;
      }
      case can::kFwReplyId: {
        can::Reply m;
        FUZZ_CHECK(can::decode(f, m) == can::Reject::kNone);
        break;
      }
      case can::emcy_id(can::kFirmwareNode): {
        can::Emcy m;
        FUZZ_CHECK(can::decode(f, can::kFirmwareNode, m) == can::Reject::kNone);
        break;
      }
      case can::heartbeat_id(can::kFirmwareNode): {
        can::Heartbeat m;
        FUZZ_CHECK(can::decode(f, can::kFirmwareNode, m) == can::Reject::kNone);
        break;
      }
      case can::kNmtId: {
        can::Nmt m;
        FUZZ_CHECK(can::decode(f, m) == can::Reject::kNone);
        break;
      }
      default:
        FUZZ_CHECK(false && "the session sent a frame outside its protocol");
    }
  }
};

// What a frame must not change when the session refuses or ignores it.
struct Snapshot {
  control::State state;
  std::uint32_t faults, refused, fault_history;
  bool feedback_ready;
  std::size_t queued;
  std::uint32_t commands;

  static Snapshot of(sim::FirmwareSession<float>& s) {
    auto& c = s.controller();
    return {c.state(),
            c.status().faults,
            c.status().refused_commands,
            c.status().fault_history,
            s.feedback_ready(),
            c.queue().size(),
            s.stats().commands};
  }
  bool operator==(const Snapshot&) const = default;
};

}  // namespace ffdrive::fuzz
