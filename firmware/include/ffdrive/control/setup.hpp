#pragma once
// Building the controller's configuration from the one robot description: encoder scaling,
// torque limits, reference limits, and default PD gains placed from the arm's inertia.

#include "ffdrive/control/config.hpp"
#include "ffdrive/control/reference.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"

namespace ffdrive::control {

// Default PD placement: each joint as a second-order loop on its own diagonal inertia M_jj at
// the reference pose, Kp = M_jj ω², Kd = 2ζ M_jj ω. ω stays well below the gear's
// locked-rotor resonance (25–45 Hz for this arm, docs/robot-model.md) so the elastic joint
// does not ring: 8 Hz with ζ = 0.9 unless the caller asks otherwise.
struct GainPlacement {
  double bandwidth_Hz = 8.0;
  double damping_ratio = 0.9;
};

template <typename S>
Gains<S> place_gains(const robot::Description& d, const JointVec<double>& q_pose_rad,
                     const GainPlacement& p = {}) {
  const auto model = robot::make_rnea_model<double>(d);
  robot::RneaData<double> data;
  const JointMat<double> m = robot::mass_matrix(model, data, q_pose_rad);
  const double w = 2.0 * 3.14159265358979323846 * p.bandwidth_Hz;
  Gains<S> g;
  for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(kNumJoints); ++j) {
    g.kp_Nm_per_rad(j) = static_cast<S>(m(j, j) * w * w);
    g.kd_Nms_per_rad(j) = static_cast<S>(2.0 * p.damping_ratio * m(j, j) * w);
  }
  return g;
}

// Every queued point must lie inside Table 1 and move at most qd_max·T from the previous one.
inline ReferenceLimits make_reference_limits(const robot::Description& d) {
  ReferenceLimits l;
  for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(kNumJoints); ++j) {
    traj::rad_to_q28(d.q_min_rad(j), l.q_min_q28(j));
    traj::rad_to_q28(d.q_max_rad(j), l.q_max_q28(j));
    traj::rad_to_q28(d.qd_max_rad_s(j) * kTick_s, l.max_step_q28(j));
  }
  return l;
}

template <typename S>
ControllerConfig<S> make_config(const robot::Description& d, const Gains<S>& gains, Method method) {
  ControllerConfig<S> c;
  c.gains = gains;
  c.method = method;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto& dr = d.drives[j];
    const auto i = static_cast<Eigen::Index>(j);
    c.counts_per_joint_rev[j] = static_cast<double>(dr.encoder_counts_per_rev) * dr.gear_ratio;
    c.zero_counts[j] = 0;
    c.direction[j] = 1;
    c.gear_ratio(i) = static_cast<S>(dr.gear_ratio);
    c.torque_limit_Nm(i) = static_cast<S>(dr.peak_joint_torque_Nm());
    c.torque_rate_limit_Nm_per_tick(i) = static_cast<S>(0.25 * dr.peak_joint_torque_Nm());
    c.q_min_rad(i) = static_cast<S>(d.q_min_rad(i));
    c.q_max_rad(i) = static_cast<S>(d.q_max_rad(i));
    c.max_velocity_rad_s(i) = static_cast<S>(1.2 * d.qd_max_rad_s(i));
    const double counts_per_rad = c.counts_per_joint_rev[j] / (2.0 * 3.14159265358979323846);
    c.max_step_change_counts[j] =
        static_cast<std::int32_t>(4.0 * d.qdd_max_rad_s2(i) * kTick_s * kTick_s * counts_per_rad) +
        64;
  }
  c.reference_limits = make_reference_limits(d);
  return c;
}

}  // namespace ffdrive::control
