// The six-axis drive device on CAN (plant side) and the exact row files (host only).
#include "ffdrive/sim/can_nodes.hpp"

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "ffdrive/control/setup.hpp"
#include "ffdrive/sim/plant.hpp"
#include "ffdrive/sim/rigid_plant.hpp"

namespace ffdrive::sim {

// ---- Plant adapters ----

void SimbodyDrivePlant::set_motor_torque(const JointVec<double>& motor_torque_Nm) {
  plant_.set_motor_torque_command(motor_torque_Nm);
}
void SimbodyDrivePlant::advance_1ms() {
  plant_.advance_1ms();
}
std::array<std::uint32_t, kNumJoints> SimbodyDrivePlant::encoders() const {
  return plant_.sensors().encoder_raw;
}
std::uint8_t SimbodyDrivePlant::saturated_mask() const {
  std::uint8_t m = 0;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    if (plant_.sensors().saturated[j])
      m = static_cast<std::uint8_t>(m | (1u << j));
  }
  return m;
}
void SimbodyDrivePlant::set_brakes(const std::array<bool, kNumJoints>& engaged) {
  plant_.set_brakes(engaged);
}
JointVec<double> SimbodyDrivePlant::motor_torque_actual_Nm() const {
  return plant_.sensors().motor_torque_actual_Nm;
}
void SimbodyDrivePlant::record(LogRow& row) const {
  record_plant(plant_.sensors(), row);
}

void RigidDrivePlant::set_motor_torque(const JointVec<double>& motor_torque_Nm) {
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto i = static_cast<Eigen::Index>(j);
    torque_joint_Nm_(i) = motor_torque_Nm(i) * desc_.drives[j].gear_ratio;
  }
}
void RigidDrivePlant::advance_1ms() {
  plant_.advance(torque_joint_Nm_);
  time_s_ += kTick_s;
}
std::array<std::uint32_t, kNumJoints> RigidDrivePlant::encoders() const {
  return plant_.encoder_raw();
}
void RigidDrivePlant::set_brakes(const std::array<bool, kNumJoints>& engaged) {
  plant_.set_brakes(engaged);
}
JointVec<double> RigidDrivePlant::motor_torque_actual_Nm() const {
  JointVec<double> m;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto i = static_cast<Eigen::Index>(j);
    m(i) = torque_joint_Nm_(i) / desc_.drives[j].gear_ratio;
  }
  return m;
}
void RigidDrivePlant::record(LogRow& row) const {
  row.time_s = time_s_;
  row.q_link_true_rad = plant_.q();
  row.motor_torque_actual_Nm = motor_torque_actual_Nm();
}

// ---- Drive node ----

DriveTuning commission_drive(const robot::Description& desc, const JointVec<double>& pose) {
  const control::Gains<double> g = control::place_gains<double>(desc, pose);
  const control::ControllerConfig<double> c =
      control::make_config<double>(desc, g, control::Method::kGravity);
  DriveTuning t;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto i = static_cast<Eigen::Index>(j);
    const double n = desc.drives[j].gear_ratio;
    t.kp_Nm_per_rad[j] = g.kp_Nm_per_rad(i) / (n * n);
    t.kd_Nms_per_rad[j] = g.kd_Nms_per_rad(i) / (n * n);
    t.rad_per_count[j] =
        2.0 * 3.14159265358979323846 / static_cast<double>(desc.drives[j].encoder_counts_per_rev);
    t.peak_Nm[j] = c.torque_limit_Nm(i) / n;
    t.rate_Nm_per_ms[j] = c.torque_rate_limit_Nm_per_tick(i) / n;
  }
  return t;
}

DriveNode::DriveNode(hal::CanPort& port, DrivePlant& plant, const DriveNodeConfig& config)
    : port_(port), plant_(plant), config_(config) {
  if (!config_.tuning.commissioned()) {
    const robot::Description& d = robot::nominal();
    config_.tuning = commission_drive(d, (d.q_min_rad + d.q_max_rad) * 0.5);
  }
  can::Frame f;
  if (can::encode(can::kDriveNode, can::Heartbeat{can::kHbBootUp}, f) == can::Reject::kNone &&
      port_.send(to_hal(f)) != hal::CanStatus::kOk) {
    ++stats_.send_failures;
  }
}

int DriveNode::service() {
  return bus_.read_all(
      port_, stats_.bus, [this](const can::Frame& f) { handle(f); },
      [this](const can::Emcy& e) {
        can::Frame out;
        if (can::encode(can::kDriveNode, e, out) == can::Reject::kNone &&
            port_.send(to_hal(out)) == hal::CanStatus::kOk) {
          ++stats_.bus.emcy_sent;
        } else {
          ++stats_.send_failures;
        }
      });
}

void DriveNode::handle(const can::Frame& f) {
  switch (f.id) {
    case can::kSyncId: {
      can::Sync s;
      const can::Reject r = can::decode(f, s);
      if (r != can::Reject::kNone)
        return reject(f, r);
      return on_sync(s);
    }
    case can::kDriveCommandId: {
      can::DriveCommand c;
      const can::Reject r = can::decode(f, c);
      if (r != can::Reject::kNone)
        return reject(f, r);
      return on_command(c);
    }
    case can::kNmtId: {
      can::Nmt m;
      const can::Reject r = can::decode(f, m);
      if (r != can::Reject::kNone)
        return reject(f, r);
      if ((m.node == 0u || m.node == can::kDriveNode) && m.command == can::kNmtStop)
        stop_requested_ = true;
      return;
    }
    default:
      break;
  }
  // The rest of the protocol is for other nodes; anything else is not ours to take.
  const std::uint32_t id = f.id;
  const bool protocol = id == can::kFwStatusId || id == can::kFwCommandId ||
                        id == can::kFwReplyId || id == can::emcy_id(can::kFirmwareNode) ||
                        id == can::heartbeat_id(can::kFirmwareNode) ||
                        id == can::kDriveFeedbackId || id == can::kDriveTorqueId;
  if (protocol) {
    ++stats_.ignored;
    return;
  }
  reject(f, can::Reject::kUnknownId);
}

void DriveNode::reject(const can::Frame& f, can::Reject r) {
  stats_.rejects.count(r);
  if (emcy_sent_this_sync_)
    return;  // at most one EMCY per tick: a flood of bad frames must not flood the bus
  emcy_sent_this_sync_ = true;
  const can::Emcy e = can::rejection_emcy(f, r, stats_.rejects.total);
  can::Frame out;
  if (can::encode(can::kDriveNode, e, out) == can::Reject::kNone &&
      port_.send(to_hal(out)) != hal::CanStatus::kOk) {
    ++stats_.send_failures;
  }
}

void DriveNode::on_command(const can::DriveCommand& c) {
  stats_.command_seq.observe(c.seq);
  if (!started_ || c.sync_counter != sync_counter_ || command_for_this_sync_) {
    ++stats_.stale_commands;  // for an older SYNC (too late) or a second one: not applied
    return;
  }
  if (c.controlword == can::kCwFaultReset) {
    fault_ = false;
    missing_ = 0;
  }
  last_command_ = c;
  have_command_ = true;
  command_for_this_sync_ = true;
  missing_ = 0;
  ++stats_.commands;
  // The command holds until the next SYNC: the plant runs that millisecond now, so the next
  // SYNC is answered at once (the round trip is the bus, not the integrator).
  step_plant();
}

void DriveNode::step_plant() {
  const std::uint16_t cw = have_command_ ? last_command_.controlword : can::kCwShutdown;
  const bool enable = !fault_ && cw == can::kCwEnableOperation;
  const bool quick = !fault_ && cw == can::kCwQuickStop && powered_;
  if (enable || quick) {
    if (enable) {
      JointVec<double> motor;
      for (std::size_t j = 0; j < kNumJoints; ++j) {
        // Cyclic synchronous torque: target + offset, both µN·m (exact integer sum).
        const std::int64_t sum = static_cast<std::int64_t>(last_command_.target_torque_uNm[j]) +
                                 last_command_.torque_offset_uNm[j];
        motor(static_cast<Eigen::Index>(j)) = static_cast<double>(sum) * 1e-6;
      }
      quick_stop_active_ = false;
      applied_Nm_ = slew(motor);
      powered_ = true;
    } else {
      applied_Nm_ = quick_stop_torque();
    }
    // The brakes open once the drive carries the load itself: its torque has ramped up to
    // what it is asked for (no slew cut this millisecond).
    brake_delay_ms_ = 0;
    if (braked_ && !slew_cut_) {
      braked_ = false;
      plant_.set_brakes({});
    }
  } else if (powered_) {
    // Not producing torque after having been enabled: the spring-applied holding brakes close.
    // A controlled shutdown (0x0006/0x0007) holds the last torque while they close, then
    // removes it; "disable voltage" (0x0000, the firmware's category 0) or the drive's own
    // fault remove it at once and the arm is unheld until they have closed.
    quick_stop_active_ = false;
    const bool hold_while_closing = !fault_ && cw != can::kCwDisableVoltage;
    if (!braked_ && ++brake_delay_ms_ >= config_.tuning.brake_engage_ms) {
      braked_ = true;
      std::array<bool, kNumJoints> all{};
      all.fill(true);
      plant_.set_brakes(all);
      ++stats_.brake_engagements;
    }
    if (braked_ || !hold_while_closing)
      applied_Nm_.setZero();
  }
  if (powered_)
    plant_.set_motor_torque(applied_Nm_);
  // Never enabled yet: the holding brakes hold the arm (the plant keeps its reset holding
  // torque), as in sim/experiment.cpp.
  plant_.advance_1ms();
}

// Quick stop (CiA 402 quick-stop option "slow down and stay in quick stop active"): the drive
// brakes and holds each axis where the quick stop began, on its own motor encoder, with the
// firmware's last torque offset (its gravity estimate) as the hold torque. Entered from
// operation enabled only (before the first enable the brakes hold the arm); left by "enable
// operation" (the firmware's command is applied again) or by shutdown (torque off).
JointVec<double> DriveNode::quick_stop_torque() {
  const std::array<std::uint32_t, kNumJoints> counts = plant_.encoders();
  if (!quick_stop_active_) {
    quick_stop_active_ = true;
    qs_hold_counts_ = counts;
    qs_prev_counts_ = counts;
    ++stats_.quick_stops;
  }
  const DriveTuning& t = config_.tuning;
  JointVec<double> motor;
  bool saturated = false;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto i = static_cast<Eigen::Index>(j);
    // Modular differences: the counters wrap, the hold does not care.
    const auto error_counts = static_cast<std::int32_t>(qs_hold_counts_[j] - counts[j]);
    const auto step_counts = static_cast<std::int32_t>(counts[j] - qs_prev_counts_[j]);
    const double speed_rad_s = step_counts * t.rad_per_count[j] / kTick_s;
    double tau = static_cast<double>(last_command_.torque_offset_uNm[j]) * 1e-6 +
                 t.kp_Nm_per_rad[j] * error_counts * t.rad_per_count[j] -
                 t.kd_Nms_per_rad[j] * speed_rad_s;
    // The same rate and peak limits as the firmware's commands: no step when the drive takes
    // over from the last command.
    if (tau > t.peak_Nm[j] || tau < -t.peak_Nm[j]) {
      tau = tau > 0.0 ? t.peak_Nm[j] : -t.peak_Nm[j];
      saturated = true;
    }
    motor(i) = tau;
  }
  qs_prev_counts_ = counts;
  ++stats_.quick_stop_ticks;
  if (saturated)
    ++stats_.quick_stop_saturated;
  return slew(motor);
}

// The drive's torque slew limit (DriveTuning). The firmware's commands move by at most its rate
// plus the wire's rounding (1 µN·m per field): that margin lets them through untouched.
JointVec<double> DriveNode::slew(const JointVec<double>& motor_Nm) {
  constexpr double kWireRounding_Nm = 2e-6;
  JointVec<double> out = motor_Nm;
  bool cut = false;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto i = static_cast<Eigen::Index>(j);
    const double rate = config_.tuning.rate_Nm_per_ms[j] + kWireRounding_Nm;
    const double prev = applied_Nm_(i);
    if (out(i) > prev + rate) {
      out(i) = prev + rate;
      cut = true;
    } else if (out(i) < prev - rate) {
      out(i) = prev - rate;
      cut = true;
    }
  }
  slew_cut_ = cut;
  if (cut)
    ++stats_.slew_limited;
  return out;
}

std::uint16_t DriveNode::statusword() const {
  std::uint16_t w = can::sw::kRemote;
  if (fault_) {
    w |= can::sw::kFault | can::sw::kCommandTimeout;
  } else if (quick_stop_active_) {
    // CiA 402 "quick stop active": operation enabled with the quick-stop bit (5) at 0.
    w |= can::sw::kReadyToSwitchOn | can::sw::kSwitchedOn | can::sw::kOperationEnabled |
         can::sw::kVoltageEnabled;
  } else if (have_command_ && last_command_.controlword == can::kCwEnableOperation) {
    w |= can::sw::kReadyToSwitchOn | can::sw::kSwitchedOn | can::sw::kOperationEnabled |
         can::sw::kVoltageEnabled | can::sw::kQuickStopOff;
  } else {
    w |= can::sw::kReadyToSwitchOn | can::sw::kQuickStopOff;
  }
  if (late_ || !bus_.error_active())
    w |= can::sw::kWarning;  // held a late command, or the CAN controller is not error-active
  if (plant_.saturated_mask() != 0u)
    w |= can::sw::kInternalLimit;
  return w;
}

void DriveNode::on_sync(const can::Sync& s) {
  ++stats_.syncs;
  emcy_sent_this_sync_ = false;
  if (started_) {
    if (s.counter != can::next_sync_counter(sync_counter_))
      ++stats_.sync_gaps;
    late_ = !command_for_this_sync_;
    if (late_) {
      // No command for the last SYNC: run the millisecond on the previous one (held), and
      // remove torque once none has come for the timeout.
      ++stats_.held_ticks;
      if (++missing_ > config_.command_timeout_syncs && !fault_) {
        fault_ = true;
        ++stats_.timeouts;
      }
      step_plant();
    }
  }
  started_ = true;
  sync_counter_ = s.counter;
  command_for_this_sync_ = false;

  can::DriveFeedback fb;
  fb.seq = tx_seq_++;
  fb.sync_counter = s.counter;
  fb.statusword = statusword();
  fb.saturated_mask = plant_.saturated_mask();
  fb.position_counts = plant_.encoders();
  can::Frame out;
  if (can::encode(fb, out) != can::Reject::kNone || port_.send(to_hal(out)) != hal::CanStatus::kOk)
    ++stats_.send_failures;
  if (config_.send_torque_actual)
    send_torque_actual(s.counter);
  if (config_.record_rows) {
    LogRow row;
    plant_.record(row);
    rows_.push_back(row);
  }
}

// The torque the current loops deliver at the instant the encoders were latched (TPDO2).
void DriveNode::send_torque_actual(std::uint8_t sync_counter) {
  can::DriveTorque t;
  t.seq = torque_seq_++;
  t.sync_counter = sync_counter;
  const JointVec<double> m = plant_.motor_torque_actual_Nm();
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    if (can::torque_to_uNm(m(static_cast<Eigen::Index>(j)), t.torque_actual_uNm[j]) !=
        can::Reject::kNone) {
      ++stats_.torque_unencodable;  // never a clamped value on the wire: the frame is skipped
      return;
    }
  }
  can::Frame out;
  if (can::encode(t, out) != can::Reject::kNone || port_.send(to_hal(out)) != hal::CanStatus::kOk) {
    ++stats_.send_failures;
    return;
  }
  ++stats_.torque_frames;
}

// ---- Exact row files ----

namespace {

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};
using File = std::unique_ptr<std::FILE, FileCloser>;

// Doubles of each half, in file order.
template <typename Fn>
void for_each_double(LogRow& r, RowHalf half, Fn&& fn) {
  auto joints = [&](JointVec<double>& v) {
    for (Eigen::Index j = 0; j < v.size(); ++j)
      fn(v(j));
  };
  if (half == RowHalf::kController) {
    joints(r.q_ref_rad);
    joints(r.qd_ref_rad_s);
    joints(r.qdd_ref_rad_s2);
    joints(r.q_meas_rad);
    joints(r.tau_pd_Nm);
    joints(r.tau_gravity_Nm);
    joints(r.tau_inertial_Nm);
    joints(r.tau_coriolis_Nm);
    joints(r.tau_friction_Nm);
    joints(r.tau_command_Nm);
  } else {
    fn(r.time_s);
    joints(r.q_link_true_rad);
    joints(r.motor_torque_actual_Nm);
    for (Eigen::Index j = 0; j < 3; ++j)
      fn(r.tool_accel_m_s2(j));
    for (Eigen::Index j = 0; j < 3; ++j)
      fn(r.tool_gravity_m_s2(j));
    fn(r.base_accel_m_s2);
  }
}

const char* half_tag(RowHalf h) {
  return h == RowHalf::kController ? "ffdrive-rows controller v1" : "ffdrive-rows plant v1";
}

}  // namespace

bool write_rows_exact(const std::string& path, const Log& rows, RowHalf half) {
  File f(std::fopen(path.c_str(), "w"));
  if (!f)
    return false;
  std::fprintf(f.get(), "# %s, %zu rows\n", half_tag(half), rows.size());
  for (const LogRow& row : rows) {
    LogRow r = row;
    if (half == RowHalf::kController) {
      std::fprintf(f.get(), "%u %u", static_cast<unsigned>(r.state),
                   static_cast<unsigned>(r.fault_code));
    } else {
      unsigned mask = 0;
      for (std::size_t j = 0; j < kNumJoints; ++j)
        mask |= r.saturated[j] ? (1u << j) : 0u;
      std::fprintf(f.get(), "%u", mask);
    }
    for_each_double(r, half, [&](double& v) { std::fprintf(f.get(), " %a", v); });
    std::fputc('\n', f.get());
  }
  return std::fflush(f.get()) == 0 && !std::ferror(f.get());
}

bool read_rows_exact(const std::string& path, Log& rows, RowHalf half, std::string& error) {
  File f(std::fopen(path.c_str(), "r"));
  if (!f) {
    error = path + ": cannot open";
    return false;
  }
  Log out;
  char line[8192];
  std::size_t n = 0;
  if (!std::fgets(line, sizeof line, f.get()) || std::strstr(line, half_tag(half)) == nullptr) {
    error = path + ": not a " + half_tag(half) + " file";
    return false;
  }
  while (std::fgets(line, sizeof line, f.get())) {
    ++n;
    LogRow r;
    char* p = line;
    char* end = nullptr;
    auto next_uint = [&](unsigned long& v) {
      v = std::strtoul(p, &end, 10);
      if (end == p)
        return false;
      p = end;
      return true;
    };
    unsigned long a = 0, b = 0;
    bool ok = next_uint(a);
    if (half == RowHalf::kController) {
      ok = ok && next_uint(b) && a <= 255 && b <= 0xFFFF;
      r.state = static_cast<std::uint8_t>(a);
      r.fault_code = static_cast<std::uint16_t>(b);
    } else {
      ok = ok && a < 64;
      for (std::size_t j = 0; j < kNumJoints; ++j)
        r.saturated[j] = ((a >> j) & 1u) != 0u;
    }
    for_each_double(r, half, [&](double& v) {
      if (!ok)
        return;
      v = std::strtod(p, &end);
      ok = end != p;
      p = end;
    });
    if (!ok) {
      error = path + ": line " + std::to_string(n + 1) + ": malformed row";
      return false;
    }
    out.push_back(r);
  }
  rows = std::move(out);
  return true;
}

bool merge_rows(const Log& controller, const Log& plant, Log& out, std::string& error) {
  if (controller.size() != plant.size()) {
    error = "controller has " + std::to_string(controller.size()) + " rows, plant " +
            std::to_string(plant.size());
    return false;
  }
  out.clear();
  out.reserve(controller.size());
  for (std::size_t i = 0; i < controller.size(); ++i) {
    LogRow r = controller[i];
    const LogRow& p = plant[i];
    r.time_s = p.time_s;
    r.q_link_true_rad = p.q_link_true_rad;
    r.motor_torque_actual_Nm = p.motor_torque_actual_Nm;
    r.saturated = p.saturated;
    r.tool_accel_m_s2 = p.tool_accel_m_s2;
    r.tool_gravity_m_s2 = p.tool_gravity_m_s2;
    r.base_accel_m_s2 = p.base_accel_m_s2;
    out.push_back(r);
  }
  return true;
}

}  // namespace ffdrive::sim
