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

// Gain bounds (docs/architecture.md "Gain bounds"), per joint from its drive alone, so they hold
// at every pose and payload. Each joint is a two-mass system: the rotor inertia B = N² J_m on
// the motor encoder the PD acts on, the gear stiffness K, the link inertia M_L beyond it (all
// joint side). place_gains() is the same law at 8 Hz on M_jj = B + M_L.
//  - Kp <= 4 K / r²: the PD's bandwidth sqrt(Kp / (B + M_L)) stays below 1/r of the joint's
//    lowest resonance sqrt(K (B + M_L) / (B M_L)) for EVERY link inertia (their squared ratio
//    Kp B M_L / (K (B + M_L)²) is largest, Kp / 4K, at M_L = B). r = 2: Kp <= K.
//  - Kd <= c B / T: above the resonance the motor sees B alone, and the sampled derivative on it
//    (backward difference, zero-order hold) is stable only for Kd T / B < 2 (Jury), less with
//    the current loop's lag and the gear; c = 1.2.
//  - Kp <= Kd / T: a P term without that much damping is driven unstable by the sample-and-hold
//    (its half-tick delay is negative damping); the placed gains have Kd / Kp = 36 T.
//  - Kp >= s τ_rated / (e_max / 2) with torque on: a static model error of s of the joint's
//    rated torque moves the held joint by at most half its following-error bound e_max.
struct GainBoundRule {
  double resonance_ratio = 2.0;      // r: lowest joint resonance / PD bandwidth, at least
  double derivative_step = 1.2;      // c: Kd T / B at most
  double model_error_share = 0.1;    // s
  double following_error_rad = 0.2;  // e_max: ControllerConfig::max_following_error_rad
};

template <typename S>
GainBounds<S> gain_bounds(const robot::Description& d, const GainBoundRule& r = {}) {
  GainBounds<S> b;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const robot::Drive& dr = d.drives[j];
    const auto i = static_cast<Eigen::Index>(j);
    b.kp_max_Nm_per_rad(i) = static_cast<S>(4.0 * dr.gear_stiffness_Nm_per_rad /
                                            (r.resonance_ratio * r.resonance_ratio));
    b.kd_max_Nms_per_rad(i) = static_cast<S>(r.derivative_step * dr.armature_kgm2() / kTick_s);
    b.kp_min_Nm_per_rad(i) = static_cast<S>(r.model_error_share * dr.rated_joint_torque_Nm() /
                                            (0.5 * r.following_error_rad));
  }
  b.kd_per_kp_min_s = static_cast<S>(kTick_s);
  return b;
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
  c.gain_bounds = gain_bounds<S>(d);
  return c;
}

}  // namespace ffdrive::control
