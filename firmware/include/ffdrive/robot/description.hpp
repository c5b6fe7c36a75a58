#pragma once
// The one description of the paper's 6-DOF arm (SI units, radians). Every other part of the
// project -- kinematics, inverse kinematics, the RNEA constant tables, the Simbody plant and the
// trajectory checks -- reads its numbers from here. docs/robot-model.md gives the reason for
// each value.
//
// API
//   struct DhRow, LinkInertial, Drive, Description       (plain data, SI units)
//   const Description& nominal();                         the controller's nominal arm
//   LinkInertial link6_with_payload(const Description&)  the payload lumped into link 6 (what
//                                                         the RNEA model and the plant use)
//
// DH convention: Craig's modified (proximal) DH. Row i describes the transform from frame i-1
// to frame i:  T(i-1,i) = RotX(alpha_{i-1}) * TransX(a_{i-1}) * RotZ(theta_i) * TransZ(d_i),
// with theta_i = q_i + offset_i. So row i holds (a_{i-1}, alpha_{i-1}, d_i, offset_i), which
// makes the paper's a1 = a3 = d3 = 0, a2 = d4 = 0.25 m read exactly as in Craig's PUMA table.
// Frame 0 (the base frame of Table 2's teach points) sits at the shoulder: on the J1 axis, at
// the height of the J2 axis. Frame i is attached to link i and rotates with joint i.
// The tool centre point is tool_m along z6 from the flange; the flange is d6 along z6 from the
// wrist centre (row 6's d_m).
//
// Payload: kept separate (payload_kg, payload_com_m, payload_inertia_com_kgm2, all in the
// link-6 frame, whose origin is the flange) so it can be changed; link6_with_payload() lumps it
// into link 6 (the plant, standard_parameters()). The controller takes it as load data
// (robot/payload.hpp): arm parameters + payload parameters on link 6.
//
// Joint zero: q = 0 has the upper arm vertical (q2 = 0), the elbow hyper-extended by 90 deg
// (q3 = 90 deg is the straight arm, q3 - 90 deg is the forward elbow bend) and a straight wrist.

#include <array>
#include <cmath>
#include <cstdint>

#include "ffdrive/types.hpp"

namespace ffdrive::robot {

// Row i of Craig's modified DH table: the transform from frame i-1 to frame i.
struct DhRow {
  double a_m;         // a_{i-1}: along x_{i-1}
  double alpha_rad;   // alpha_{i-1}: about x_{i-1}
  double d_m;         // d_i: along z_i
  double offset_rad;  // theta_i = q_i + offset_i
};

// Rigid-link inertial data in the link's own DH frame.
struct LinkInertial {
  double mass_kg;
  Vec3<double> com_m;             // centre of mass in link frame
  Mat3<double> inertia_com_kgm2;  // about the COM, axes of the link frame
};

// One joint drive: motor + gear. Motor-side quantities are before the gear, friction and
// stiffness are on the output (joint) side.
struct Drive {
  double gear_ratio;                     // N = motor angle / joint angle
  double rotor_inertia_kgm2;             // J_m, motor side; armature on the joint is N^2 J_m
  double motor_rated_torque_Nm;          // motor side
  double motor_peak_torque_Nm;           // motor side
  std::uint32_t encoder_counts_per_rev;  // motor side
  double coulomb_Nm;                     // output side
  double viscous_Nms_per_rad;            // output side
  double stribeck_Nm;                    // extra breakaway torque at standstill, output side
  double stribeck_velocity_rad_s;        // velocity over which the breakaway excess fades
  double sign_smoothing_rad_s;           // width of the smooth sign (pre-sliding zone)
  double gear_stiffness_Nm_per_rad;      // output side
  double gear_damping_Nms_per_rad;       // output side
  double current_loop_bandwidth_Hz;

  double armature_kgm2() const { return gear_ratio * gear_ratio * rotor_inertia_kgm2; }
  double peak_joint_torque_Nm() const { return gear_ratio * motor_peak_torque_Nm; }
  double rated_joint_torque_Nm() const { return gear_ratio * motor_rated_torque_Nm; }
};

struct Description {
  std::array<DhRow, kNumJoints> dh;
  std::array<LinkInertial, kNumJoints> links;  // rigid links, WITHOUT the payload
  std::array<Drive, kNumJoints> drives;
  JointVec<double> q_min_rad, q_max_rad;  // Table 1
  JointVec<double> qd_max_rad_s;
  JointVec<double> qdd_max_rad_s2;
  Vec3<double> gravity_m_s2;  // in frame 0
  double tool_m;              // flange -> tool centre point, along z6
  double shoulder_height_m;   // frame 0 above the mounting flange (for the plant's base)
  double payload_kg;
  Vec3<double> payload_com_m;             // in the link-6 frame
  Mat3<double> payload_inertia_com_kgm2;  // about the payload COM, link-6 axes
};

namespace detail {

inline constexpr double kDeg = 3.14159265358979323846 / 180.0;

inline Mat3<double> inertia(double ixx, double iyy, double izz, double ixy, double ixz,
                            double iyz) {
  Mat3<double> m;
  m << ixx, ixy, ixz, ixy, iyy, iyz, ixz, iyz, izz;
  return m;
}

inline Drive drive(double n, double jm, double rated, double peak, std::uint32_t counts, double fc,
                   double fv, double fs, double vs, double eps, double k, double c) {
  // 2 kHz current loop on every axis: a typical servo drive's torque bandwidth.
  return Drive{n, jm, rated, peak, counts, fc, fv, fs, vs, eps, k, c, 2000.0};
}

// a_{i-1}, alpha_{i-1}, d_i, offset_i (see docs/robot-model.md). A constant, so the DH
// structure the RNEA is written for (robot/dh_structure.hpp) is checked against it at compile
// time.
inline constexpr std::array<DhRow, kNumJoints> kNominalDh = {
    DhRow{0.0, 0.0, 0.0, 0.0},                    // J1: vertical axis through the shoulder
    DhRow{0.0, -90.0 * kDeg, 0.0, -90.0 * kDeg},  // J2: q2 = 0 is the upper arm vertical
    DhRow{0.25, 0.0, 0.0, 180.0 * kDeg},          // J3: a2 = 0.25 m; q3 = 90 deg is straight
    DhRow{0.0, -90.0 * kDeg, 0.25, 0.0},          // J4: d4 = 0.25 m forearm to wrist centre
    DhRow{0.0, 90.0 * kDeg, 0.0, 0.0},            // J5
    DhRow{0.0, -90.0 * kDeg, 0.065, 0.0}};        // J6: d6 wrist centre -> flange

inline Description make_nominal() {
  using detail::kDeg;
  Description d{};
  d.dh = kNominalDh;
  // mass, COM (link frame), inertia about the COM: a ~12 kg small 3C arm of 500 mm reach
  // (turret, upper arm, elbow housing, forearm tube, wrist, flange; docs/robot-model.md §2).
  d.links = {
      LinkInertial{4.0, Vec3<double>(0.0, 0.01, -0.06),
                   inertia(0.020, 0.018, 0.012, 0.0, 0.0, 0.0008)},
      LinkInertial{3.5, Vec3<double>(0.11, 0.0, 0.02),
                   inertia(0.0045, 0.024, 0.023, 0.0002, -0.0006, 0.0)},
      LinkInertial{2.0, Vec3<double>(0.0, 0.03, 0.01),
                   inertia(0.0040, 0.0025, 0.0040, 0.0, 0.0, 0.0002)},
      LinkInertial{1.5, Vec3<double>(0.0, 0.005, -0.10),
                   inertia(0.0060, 0.0058, 0.0012, 0.0, 0.0, 0.0001)},
      LinkInertial{0.6, Vec3<double>(0.0, -0.01, 0.005),
                   inertia(0.0006, 0.0004, 0.0006, 0.0, 0.0, 0.0)},
      LinkInertial{0.2, Vec3<double>(0.0, 0.0, 0.05),
                   inertia(0.00012, 0.00012, 0.00015, 0.0, 0.0, 0.0)},
  };
  // N, J_m, rated, peak, encoder, Fc, Fv, Fs, v_s, eps, K, D. 200/200/100/50/50/50 W servo
  // motors (catalogue rotor inertia and torques), harmonic drives (80-100 arm, 50 on J6),
  // Coulomb 5 % of rated joint torque, breakaway excess ~30 % of it (docs/robot-model.md §3).
  constexpr std::uint32_t k20bit = 1u << 20;
  constexpr std::uint32_t k17bit = 1u << 17;
  d.drives = {drive(80.0, 2.6e-5, 0.64, 1.91, k20bit, 2.6, 0.8, 0.8, 0.1, 0.02, 6000.0, 5.0),
              drive(80.0, 2.6e-5, 0.64, 1.91, k20bit, 2.6, 0.8, 0.8, 0.1, 0.02, 6000.0, 5.0),
              drive(100.0, 6.6e-6, 0.32, 0.95, k20bit, 1.6, 0.4, 0.5, 0.1, 0.02, 3000.0, 2.0),
              drive(80.0, 2.5e-6, 0.16, 0.48, k17bit, 0.64, 0.1, 0.2, 0.1, 0.02, 1500.0, 0.5),
              drive(80.0, 2.5e-6, 0.16, 0.48, k17bit, 0.64, 0.1, 0.2, 0.1, 0.02, 1500.0, 0.5),
              drive(50.0, 2.5e-6, 0.16, 0.48, k17bit, 0.40, 0.05, 0.12, 0.1, 0.02, 1000.0, 0.2)};
  // Table 1.
  d.q_min_rad << -170.0 * kDeg, -115.0 * kDeg, 40.0 * kDeg, -185.0 * kDeg, -125.0 * kDeg,
      -360.0 * kDeg;
  d.q_max_rad << 170.0 * kDeg, 115.0 * kDeg, 220.0 * kDeg, 185.0 * kDeg, 125.0 * kDeg, 360.0 * kDeg;
  // 6000 rpm motors through the gear ratios; the gate path needs at most 396 deg/s (J1).
  d.qd_max_rad_s << 450.0 * kDeg, 450.0 * kDeg, 360.0 * kDeg, 450.0 * kDeg, 450.0 * kDeg,
      720.0 * kDeg;
  // Planning limits with >= 45 % margin over the gate path's worst case (docs/robot-model.md §4).
  d.qdd_max_rad_s2 << 20000.0 * kDeg, 20000.0 * kDeg, 20000.0 * kDeg, 30000.0 * kDeg,
      30000.0 * kDeg, 40000.0 * kDeg;
  d.gravity_m_s2 = Vec3<double>(0.0, 0.0, -9.81);
  d.tool_m = 0.035;            // short gripper: 100 mm wrist centre -> TCP with d6
  d.shoulder_height_m = 0.20;  // frame 0 (shoulder) above the mounting flange
  d.payload_kg = 3.0;          // paper section 4.2
  // 85 mm along z6 from frame 6's origin, the flange (docs/robot-model.md, "Payload as load
  // data": once meant as 20 mm past the flange; the number is kept).
  d.payload_com_m = Vec3<double>(0.0, 0.0, 0.065 + 0.02);
  d.payload_inertia_com_kgm2 = inertia(0.0032, 0.0032, 0.0032, 0.0, 0.0, 0.0);  // 80 mm cube
  return d;
}

}  // namespace detail

// The controller's nominal arm, built once.
inline const Description& nominal() {
  static const Description kNominal = detail::make_nominal();
  return kNominal;
}

// Link 6 with the payload lumped in (parallel-axis theorem): what the dynamics uses.
inline LinkInertial link6_with_payload(const Description& d) {
  const LinkInertial& l = d.links[5];
  const double m = l.mass_kg + d.payload_kg;
  LinkInertial out{m, Vec3<double>::Zero(), Mat3<double>::Zero()};
  if (m <= 0.0) {
    return out;
  }
  out.com_m = (l.mass_kg * l.com_m + d.payload_kg * d.payload_com_m) / m;
  auto shift = [](double mass, const Vec3<double>& r) {
    // Inertia of a point mass at r about the origin: m (|r|^2 I - r r^T).
    return Mat3<double>(mass * (r.squaredNorm() * Mat3<double>::Identity() - r * r.transpose()));
  };
  out.inertia_com_kgm2 = l.inertia_com_kgm2 + shift(l.mass_kg, l.com_m - out.com_m) +
                         d.payload_inertia_com_kgm2 +
                         shift(d.payload_kg, d.payload_com_m - out.com_m);
  return out;
}

}  // namespace ffdrive::robot
