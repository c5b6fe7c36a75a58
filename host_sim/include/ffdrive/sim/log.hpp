#pragma once
// One row per 1 ms control tick of an experiment run, and its CSV writer (host only).
//
// The row holds what the paper recorded (reference, motor-encoder angle, accelerometers) plus
// every torque term of the controller, so one CSV is enough to redraw Fig. 6-10 and to recompute
// every metric. Torques are joint-side (output of the gear) in N·m; angles in rad.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "ffdrive/types.hpp"

namespace ffdrive::sim {

struct PlantSensors;
struct MetricsConfig;

struct LogRow {
  double time_s = 0.0;
  // Reference used by the controller at this tick (q*, and its differences from the difference
  // window, docs/trajectory.md).
  JointVec<double> q_ref_rad = JointVec<double>::Zero();
  JointVec<double> qd_ref_rad_s = JointVec<double>::Zero();
  JointVec<double> qdd_ref_rad_s2 = JointVec<double>::Zero();
  // Joint angle decoded by the firmware from the motor encoders (what the paper plotted).
  JointVec<double> q_meas_rad = JointVec<double>::Zero();
  // Plant truth, for diagnosis only (the controller never sees it).
  JointVec<double> q_link_true_rad = JointVec<double>::Zero();
  // Torque terms of the command, joint side (eq. 1, 12, 17).
  JointVec<double> tau_pd_Nm = JointVec<double>::Zero();
  JointVec<double> tau_gravity_Nm = JointVec<double>::Zero();
  JointVec<double> tau_inertial_Nm = JointVec<double>::Zero();
  JointVec<double> tau_coriolis_Nm = JointVec<double>::Zero();
  JointVec<double> tau_friction_Nm = JointVec<double>::Zero();
  JointVec<double> tau_command_Nm = JointVec<double>::Zero();  // sum, after the controller's limit
  // Motor torque delivered by the current loop (motor side, N·m), and whether it saturated.
  JointVec<double> motor_torque_actual_Nm = JointVec<double>::Zero();
  std::array<bool, kNumJoints> saturated{};
  // Tool accelerometer: specific force in the tool frame (gravity included), noisy, raw.
  Vec3<double> tool_accel_m_s2 = Vec3<double>::Zero();
  // Gravity vector expressed in the tool frame (from the plant's tool orientation): adding it to
  // the specific force gives the tool's linear acceleration ("gravity removed").
  Vec3<double> tool_gravity_m_s2 = Vec3<double>::Zero();
  double base_accel_m_s2 = 0.0;  // 1-axis base accelerometer, specific force, noisy, raw
  std::uint8_t state = 0;        // controller state (ffdrive::control::State as an integer)
  std::uint16_t fault_code = 0;  // 0: no fault latched
};

using Log = std::vector<LogRow>;

// Copies the plant's sensor readings and truth into the row (time, truth, accelerometers,
// delivered motor torque, saturation flags); the controller fills the rest.
void record_plant(const PlantSensors& sensors, LogRow& row);

// Writes the log as CSV: a header row, then one row per tick, fixed "%.10g" formatting (the
// same log gives the same bytes). Derived columns are appended (tool linear acceleration
// low-passed, base acceleration high-passed, tracking error), computed with the filters of
// metrics.hpp so plots and metrics agree. Returns false when the file cannot be written.
bool write_csv(const std::string& path, const Log& log);
// The same with the filters of `config` (pass the config given to compute_metrics).
bool write_csv(const std::string& path, const Log& log, const MetricsConfig& config);

// The header line (without newline), for tests and readers.
std::string csv_header();

}  // namespace ffdrive::sim
