// CSV writer of the per-tick log (host only: file I/O, strings).
#include "ffdrive/sim/log.hpp"

#include <cstdio>
#include <memory>

#include "ffdrive/sim/metrics.hpp"
#include "ffdrive/sim/plant.hpp"

namespace ffdrive::sim {

void record_plant(const PlantSensors& sensors, LogRow& row) {
  row.time_s = sensors.time_s;
  row.q_link_true_rad = sensors.q_link_true_rad;
  row.motor_torque_actual_Nm = sensors.motor_torque_actual_Nm;
  row.saturated = sensors.saturated;
  row.tool_accel_m_s2 = sensors.tool_accel_m_s2;
  row.tool_gravity_m_s2 = sensors.tool_gravity_m_s2;
  row.base_accel_m_s2 = sensors.base_accel_m_s2;
}

namespace {

void joint_names(std::string& h, const char* stem) {
  for (std::size_t j = 1; j <= kNumJoints; ++j) {
    h += ',';
    h += stem;
    h += std::to_string(j);
  }
}

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

void put(std::string& line, double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, ",%.10g", v);
  line += buf;
}

void put_joints(std::string& line, const JointVec<double>& v) {
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    put(line, v(static_cast<Eigen::Index>(j)));
  }
}

}  // namespace

std::string csv_header() {
  std::string h = "time_s";
  joint_names(h, "q_ref_rad_");
  joint_names(h, "qd_ref_rad_s_");
  joint_names(h, "qdd_ref_rad_s2_");
  joint_names(h, "q_meas_rad_");
  joint_names(h, "q_true_rad_");
  joint_names(h, "tau_pd_Nm_");
  joint_names(h, "tau_gravity_Nm_");
  joint_names(h, "tau_inertial_Nm_");
  joint_names(h, "tau_coriolis_Nm_");
  joint_names(h, "tau_friction_Nm_");
  joint_names(h, "tau_command_Nm_");
  joint_names(h, "motor_torque_actual_Nm_");
  joint_names(h, "saturated_");
  h += ",tool_ax_m_s2,tool_ay_m_s2,tool_az_m_s2";
  h += ",tool_gx_m_s2,tool_gy_m_s2,tool_gz_m_s2";
  h += ",base_a_m_s2,state,fault_code";
  // Derived columns (metrics.hpp filters).
  joint_names(h, "error_rad_");
  h += ",tool_lin_filt_x_m_s2,tool_lin_filt_y_m_s2,tool_lin_filt_z_m_s2,base_a_hp_m_s2";
  return h;
}

bool write_csv(const std::string& path, const Log& log) {
  return write_csv(path, log, MetricsConfig{});
}

bool write_csv(const std::string& path, const Log& log, const MetricsConfig& cfg) {
  std::unique_ptr<std::FILE, FileCloser> f(std::fopen(path.c_str(), "wb"));
  if (!f) {
    return false;
  }
  const auto tool = tool_linear_accel_filtered_m_s2(log, cfg);
  const auto base = base_accel_highpassed_m_s2(log, cfg);
  std::string line = csv_header();
  line += '\n';
  bool ok = std::fputs(line.c_str(), f.get()) >= 0;
  for (std::size_t i = 0; i < log.size() && ok; ++i) {
    const LogRow& r = log[i];
    line.clear();
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.10g", r.time_s);
    line += buf;
    put_joints(line, r.q_ref_rad);
    put_joints(line, r.qd_ref_rad_s);
    put_joints(line, r.qdd_ref_rad_s2);
    put_joints(line, r.q_meas_rad);
    put_joints(line, r.q_link_true_rad);
    put_joints(line, r.tau_pd_Nm);
    put_joints(line, r.tau_gravity_Nm);
    put_joints(line, r.tau_inertial_Nm);
    put_joints(line, r.tau_coriolis_Nm);
    put_joints(line, r.tau_friction_Nm);
    put_joints(line, r.tau_command_Nm);
    put_joints(line, r.motor_torque_actual_Nm);
    for (bool s : r.saturated) {
      line += s ? ",1" : ",0";
    }
    for (int k = 0; k < 3; ++k) {
      put(line, r.tool_accel_m_s2(k));
    }
    for (int k = 0; k < 3; ++k) {
      put(line, r.tool_gravity_m_s2(k));
    }
    put(line, r.base_accel_m_s2);
    line += ',' + std::to_string(static_cast<unsigned>(r.state));
    line += ',' + std::to_string(static_cast<unsigned>(r.fault_code));
    put_joints(line, r.q_ref_rad - r.q_meas_rad);
    for (std::size_t k = 0; k < 3; ++k) {
      put(line, tool[i][k]);
    }
    put(line, base[i]);
    line += '\n';
    ok = std::fputs(line.c_str(), f.get()) >= 0;
  }
  return ok;
}

}  // namespace ffdrive::sim
