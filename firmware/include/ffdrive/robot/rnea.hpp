#pragma once
// Recursive Newton-Euler inverse dynamics of the arm, templated on the scalar S, with a
// Model/Data split: a const RneaModel<S> holding every run-time constant of this robot (frame
// origins, link parameters, drive terms; the DH structure itself is compiled in) and a mutable
// RneaData<S> workspace; no allocation, fixed-size types only.
//
// API
//   using StdParams = Eigen::Matrix<double, kNumStdParams, 1>;   standard parameters, see below
//   StdParams standard_parameters(const Description&)            the description's pi, its
//                                                                payload lumped into link 6
//   StdParams arm_parameters(const Description&)                 the arm alone (no payload)
//   StdParams with_payload(arm, payload), without_payload(model, payload)
//       add / remove a payload's 10 inertial parameters on link 6 (linear: exact)
//   struct ModelParams { arm, payload }                          the model as load data
//   InertialParams link_parameters(pi, link)                     one link's 10 of pi
//   void set_link_parameters(RneaModel<S>&, link, InertialParams) rebuild one link's constants
//       in place (the controller's run-time payload change, no allocation); link_constants<S>()
//       and set_link() are the same in two steps (convert now, copy at the tick boundary)
//   RneaModel<S> make_rnea_model<S>(const Description&)          nominal model (payload in link 6);
//       traps on a description whose DH table breaks kArmShape (robot/dh_structure.hpp)
//   RneaModel<S> make_rnea_model<S>(const Description&, const StdParams& pi)
//       same kinematics and friction shape velocities, dynamic parameters from pi (any pi, also
//       one rebuilt from identified base parameters; masses need not be physical)
//   const JointVec<S>& inverse_dynamics(model, data, q, qd, qdd)
//       tau = M(q) qdd + C(q, qd) qd + G(q) + F(qd), armature N^2 Jm included  (paper eq. 16)
//   const JointVec<S>& gravity(model, data, q)                   G(q)           (paper eq. 11)
//   const TorqueTerms<S>& inverse_dynamics_terms(model, data, q, qd, qdd)
//       inertial M(q) qdd, coriolis C(q, qd) qd, gravity G(q), friction F(qd) and their sum,
//       three passes sharing the link angles (about three chains: for logs, not the tick)
//   const JointMat<S>& mass_matrix(model, data, q)               M(q) incl. armature (diagnostic)
//   const JointVec<S>& coriolis(model, data, q, qd)              C(q, qd) qd       (diagnostic)
//   S friction_torque(model, joint, qd)                          F_i(qd_i)
//   void regressor(model, data, q, qd, qdd, Regressor<S>& Y)     tau = Y pi
//   generic::inverse_dynamics, gravity, coriolis, mass_matrix, inverse_dynamics_terms
//       the same on the generic recursion (full 3x3 rotations): the tests' reference
//
// Standard parameters pi (kParamsPerJoint = 14 per joint j, index 14 j + k), link j in its own
// DH frame, inertia about the frame ORIGIN (not the COM), so the RNEA is linear in pi:
//   k = 0..5   XX XY XZ YY YZ ZZ    inertia about the link origin [kg m^2]
//   k = 6..8   MX MY MZ             first moment m c [kg m]
//   k = 9      M                    mass [kg]
//   k = 10     IA                   armature N^2 Jm on the joint [kg m^2]
//   k = 11..13 FC FV FS             Coulomb [N m], viscous [N m s/rad], breakaway excess [N m]
//
// Friction (smooth sign and bump through math::friction_sign / friction_bump):
//   F(qd) = (FC + FS vs^2 / (qd^2 + vs^2)) qd / sqrt(qd^2 + eps^2) + FV qd
// eps is the smooth-sign width (a pre-sliding zone: torque grows linearly through zero velocity)
// and vs the velocity over which the breakaway excess FS fades (a rational Stribeck bump). Both
// are shape constants from the description, held squared (floating point, Q31.32) and inverted
// (Q15.16: x / sqrt(1 + x^2), 1 / (1 + x^2) of x = qd / width, no division in the tick); the
// model is linear in FC, FV, FS.
//
// Units (ModelUnits): the model's constants and the recursion's quantities are in SI for
// double, float and Q31.32. Q15.16 runs the same text in normalised units (length 1/8 m, time
// 1/8 s, mass 1 kg; torque unit 1 N m): make_rnea_model and link_constants scale the constants,
// and the caller (control/feedforward.hpp) scales qd by T0 and qdd by T0^2 on the way in.
//
// Recursion (Craig, outward in link frames; R = R(i-1,i), p = origin of frame i in frame i-1):
//   w_i   = R^T w_{i-1} + qd_i z
//   wd_i  = R^T wd_{i-1} + (R^T w_{i-1}) x qd_i z + qdd_i z
//   vd_i  = R^T (wd_{i-1} x p + w_{i-1} x (w_{i-1} x p) + vd_{i-1}),   vd_0 = -g (gravity)
//   F_i   = m vd_i + wd_i x h + w_i x (w_i x h),  N_i = I wd_i + w_i x (I w_i) + h x vd_i
// and inward f_i = F_i + R f_{i+1}, n_i = N_i + R n_{i+1} + p x (R f_{i+1}), tau_i = n_i . z.
//
// The recursion is written for the arm's DH structure, fixed at compile time
// (robot/dh_structure.hpp): every R is a signed axis permutation times a rotation about z
// (R v, R^T v: four multiplies, two adds; no 3x3 products), the zero origin terms are not
// computed, the base link gives only n1 . z and link 2's force is not formed. One text for every
// scalar (double, float, Q31.32); make_rnea_model refuses a description that breaks the
// structure. Each pass carries only the inputs it is given (qd, qdd, gravity): G(q) is the
// gravity chain alone, and the split call runs three passes -- qdd only, velocity products only,
// gravity only -- on one set of link angles, because the recursion is linear in each of them.
// generic::inverse_dynamics & co. are the same functions on full 3x3 rotations (any DH table):
// the reference the tests compare against, and the regressor's kinematic chain.

#include <array>
#include <cstddef>
#include <utility>

#include "ffdrive/math.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/dh_structure.hpp"
#include "ffdrive/robot/kinematics.hpp"
#include "ffdrive/robot/payload.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::robot {

inline constexpr int kParamsPerJoint = 14;
inline constexpr int kNumStdParams = kParamsPerJoint * static_cast<int>(kNumJoints);

enum StdParamIndex : int {
  kXX = 0,
  kXY,
  kXZ,
  kYY,
  kYZ,
  kZZ,
  kMX,
  kMY,
  kMZ,
  kM,
  kIA,
  kFC,
  kFV,
  kFS,
};

inline constexpr std::array<const char*, kParamsPerJoint> kStdParamNames = {
    "XX", "XY", "XZ", "YY", "YZ", "ZZ", "MX", "MY", "MZ", "M", "IA", "FC", "FV", "FS"};

using StdParams = Eigen::Matrix<double, kNumStdParams, 1>;
template <typename S>
using Regressor = Eigen::Matrix<S, static_cast<int>(kNumJoints), kNumStdParams>;

template <typename S>
struct TorqueTerms {
  JointVec<S> inertial;  // M(q) qdd, armature included
  JointVec<S> coriolis;  // C(q, qd) qd
  JointVec<S> gravity;   // G(q)
  JointVec<S> friction;  // F(qd)
  JointVec<S> total;     // their sum
};

// The units the recursion runs in for the scalar S (see the header comment). Every RneaModel
// field is in these units: for S = Q15.16 origin_m is in 1/8 m, mass_kg in kg, inertia in
// kg (1/8 m)^2, and so on; the field names keep the SI unit they have for the other scalars.
struct ModelUnits {
  double length_m = 1.0;
  double time_s = 1.0;
  double mass_kg = 1.0;
  // Factors SI value -> model value.
  constexpr double length() const { return 1.0 / length_m; }
  constexpr double mass() const { return 1.0 / mass_kg; }
  constexpr double first_moment() const { return 1.0 / (mass_kg * length_m); }
  constexpr double inertia() const { return 1.0 / (mass_kg * length_m * length_m); }
  constexpr double torque() const { return time_s * time_s * inertia(); }
  constexpr double damping() const { return time_s * inertia(); }     // N m s / rad
  constexpr double velocity() const { return time_s; }                // rad/s
  constexpr double acceleration() const { return time_s * time_s; }   // rad/s^2
  constexpr double inverse_velocity() const { return 1.0 / time_s; }  // s/rad
  constexpr double linear_acceleration() const { return time_s * time_s / length_m; }
};

template <typename S>
struct ModelUnitsOf {
  static constexpr ModelUnits kUnits{};
};
// Q15.16: every RNEA quantity of the envelope between ~1e-3 and ~1e3 (docs/fixed-point.md).
template <>
struct ModelUnitsOf<fixed::Q16> {
  static constexpr ModelUnits kUnits{0.125, 0.125, 1.0};
};
template <typename S>
inline constexpr ModelUnits kModelUnits = ModelUnitsOf<S>::kUnits;

template <typename S>
struct RneaModel {
  KinematicModel<S> kin;
  std::array<S, kNumJoints> mass_kg;
  std::array<Vec3<S>, kNumJoints> first_moment_kgm;     // m c in the link frame
  std::array<Mat3<S>, kNumJoints> inertia_origin_kgm2;  // about the link origin
  JointVec<S> armature_kgm2;
  JointVec<S> coulomb_Nm, viscous_Nms_per_rad, stribeck_Nm;
  JointVec<S> stribeck_velocity_sq, smoothing_velocity_sq;    // vs^2, eps^2 [rad^2/s^2]
  JointVec<S> inv_stribeck_velocity, inv_smoothing_velocity;  // 1/vs, 1/eps [s/rad]
  Vec3<S> gravity_m_s2;                                       // in frame 0
  // The inputs the fixed-point range analysis covers (docs/fixed-point.md): |qd| up to
  // kInputLimitQd qd_max, |qdd| up to kInputLimitQdd qdd_max of the description, per joint. The
  // feedforward stage limits (and counts) Q15.16 inputs beyond them; unused by floating point.
  JointVec<S> input_limit_qd, input_limit_qdd;
};

// What the queue lets through is q̇* <= 1.67 qd_max and q̈* <= 22 qdd_max (five-point rule on
// steps of at most qd_max T), plus the half-tick lead q̈* T / 2 on q̇*.
inline constexpr double kInputLimitQd = 2.5;
inline constexpr double kInputLimitQdd = 24.0;

template <typename S>
struct RneaData {
  std::array<S, kNumJoints> cos_theta, sin_theta;  // of theta_i = q_i + offset_i (DH recursion)
  std::array<Mat3<S>, kNumJoints> rot;             // R(i-1, i) at the current q (generic one)
  // Per link: angular velocity, and (angular, linear) accelerations of each chain.
  std::array<Vec3<S>, kNumJoints> w, wd, vd;   // full (or one chain when split)
  std::array<Vec3<S>, kNumJoints> wd_a, vd_a;  // qdd chain
  std::array<Vec3<S>, kNumJoints> wd_c, vd_c;  // velocity-product chain
  std::array<Vec3<S>, kNumJoints> vd_g;        // gravity chain (wd_g = 0)
  std::array<Vec3<S>, kNumJoints> f, n;        // link wrenches (full / one chain)
  std::array<Vec3<S>, kNumJoints> f_a, n_a, f_c, n_c, f_g, n_g;
  JointVec<S> tau;
  JointVec<S> zero;
  TorqueTerms<S> terms;
  JointMat<S> mass;
  RneaData() { zero.setZero(); }
};

// --- parameters -------------------------------------------------------------------------------

inline StdParams standard_parameters(const Description& d) {
  StdParams pi = StdParams::Zero();
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const LinkInertial l = j + 1 == kNumJoints ? link6_with_payload(d) : d.links[j];
    // Inertia about the link origin: I_o = I_c + m (|c|^2 1 - c c^T).
    const Mat3<double> io =
        l.inertia_com_kgm2 + l.mass_kg * (l.com_m.squaredNorm() * Mat3<double>::Identity() -
                                          l.com_m * l.com_m.transpose());
    const Eigen::Index b = static_cast<Eigen::Index>(j) * kParamsPerJoint;
    pi(b + kXX) = io(0, 0);
    pi(b + kXY) = io(0, 1);
    pi(b + kXZ) = io(0, 2);
    pi(b + kYY) = io(1, 1);
    pi(b + kYZ) = io(1, 2);
    pi(b + kZZ) = io(2, 2);
    pi(b + kMX) = l.mass_kg * l.com_m.x();
    pi(b + kMY) = l.mass_kg * l.com_m.y();
    pi(b + kMZ) = l.mass_kg * l.com_m.z();
    pi(b + kM) = l.mass_kg;
    const Drive& dr = d.drives[j];
    pi(b + kIA) = dr.armature_kgm2();
    pi(b + kFC) = dr.coulomb_Nm;
    pi(b + kFV) = dr.viscous_Nms_per_rad;
    pi(b + kFS) = dr.stribeck_Nm;
  }
  return pi;
}

// The arm alone: every link's own parameters, link 6 WITHOUT the payload, and the drives.
inline StdParams arm_parameters(const Description& d) {
  StdParams pi = StdParams::Zero();
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const LinkInertial& l = d.links[j];
    const InertialParams p = inertial_parameters(l.mass_kg, l.com_m, l.inertia_com_kgm2);
    const Eigen::Index b = static_cast<Eigen::Index>(j) * kParamsPerJoint;
    for (int k = 0; k < kNumInertialParams; ++k)
      pi(b + k) = p[static_cast<std::size_t>(k)];
    const Drive& dr = d.drives[j];
    pi(b + kIA) = dr.armature_kgm2();
    pi(b + kFC) = dr.coulomb_Nm;
    pi(b + kFV) = dr.viscous_Nms_per_rad;
    pi(b + kFS) = dr.stribeck_Nm;
  }
  return pi;
}

inline InertialParams link_parameters(const StdParams& pi, std::size_t link) {
  InertialParams p{};
  const Eigen::Index b = static_cast<Eigen::Index>(link) * kParamsPerJoint;
  for (int k = 0; k < kNumInertialParams; ++k)
    p[static_cast<std::size_t>(k)] = pi(b + k);
  return p;
}

// Link 6 of `pi` plus sign × the payload's parameters (the RNEA is linear in them).
inline StdParams add_payload(const StdParams& pi, const Payload& payload, double sign) {
  StdParams out = pi;
  const InertialParams p = inertial_parameters(payload);
  const Eigen::Index b = static_cast<Eigen::Index>(kNumJoints - 1) * kParamsPerJoint;
  for (int k = 0; k < kNumInertialParams; ++k)
    out(b + k) += sign * p[static_cast<std::size_t>(k)];
  return out;
}
inline StdParams with_payload(const StdParams& arm, const Payload& payload) {
  return add_payload(arm, payload, 1.0);
}
inline StdParams without_payload(const StdParams& model, const Payload& payload) {
  return add_payload(model, payload, -1.0);
}

// The controller's dynamics as load data: the arm's parameters and the payload it is told.
// payload_lumped: the arm vector already contains an unknown payload (a format-1 parameter
// file, an identification without a known payload); there is then no load data to change.
struct ModelParams {
  StdParams arm = StdParams::Zero();
  Payload payload;
  bool payload_lumped = false;
  StdParams model() const { return with_payload(arm, payload); }
};

inline ModelParams nominal_model_params(const Description& d) {
  return ModelParams{arm_parameters(d), payload_of(d), false};
}

// One link's inertial constants in the scalar S (double -> S once, as make_rnea_model does).
template <typename S>
struct LinkConstants {
  S mass_kg;
  Vec3<S> first_moment_kgm;     // m c
  Mat3<S> inertia_origin_kgm2;  // about the link origin
};

template <typename S>
LinkConstants<S> link_constants(const InertialParams& p) {
  constexpr ModelUnits u = kModelUnits<S>;
  Mat3<double> io;
  io << p[kXX], p[kXY], p[kXZ], p[kXY], p[kYY], p[kYZ], p[kXZ], p[kYZ], p[kZZ];
  return LinkConstants<S>{static_cast<S>(p[kM] * u.mass()),
                          (Vec3<double>(p[kMX], p[kMY], p[kMZ]) * u.first_moment()).cast<S>(),
                          (io * u.inertia()).cast<S>()};
}

// Rebuilds one link's constants of a model in place, e.g. link 6 = arm + a new payload.
template <typename S>
void set_link(RneaModel<S>& m, std::size_t link, const LinkConstants<S>& c) {
  m.mass_kg[link] = c.mass_kg;
  m.first_moment_kgm[link] = c.first_moment_kgm;
  m.inertia_origin_kgm2[link] = c.inertia_origin_kgm2;
}

template <typename S>
void set_link_parameters(RneaModel<S>& m, std::size_t link, const InertialParams& p) {
  set_link(m, link, link_constants<S>(p));
}

template <typename S>
RneaModel<S> make_rnea_model(const Description& d, const StdParams& pi) {
  // The recursion is compiled for the arm's DH structure (robot/dh_structure.hpp, kArmShape).
  // A description that breaks it would get wrong torques without any sign, so building its model
  // stops here (a trap on host and target; boot code reports check_dh_structure() first).
  if (check_dh_structure(d).error != DhError::kOk)
    __builtin_trap();
  constexpr ModelUnits u = kModelUnits<S>;
  RneaModel<S> m{};
  m.kin = make_kinematic_model<S>(d);
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const DhRow& r = d.dh[i];
    m.kin.origin_m[i] =
        (Vec3<double>(r.a_m, -std::sin(r.alpha_rad) * r.d_m, std::cos(r.alpha_rad) * r.d_m) *
         u.length())
            .cast<S>();
  }
  m.kin.tool_m = static_cast<S>(d.tool_m * u.length());
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const Eigen::Index b = static_cast<Eigen::Index>(j) * kParamsPerJoint;
    const Eigen::Index e = static_cast<Eigen::Index>(j);
    set_link_parameters(m, j, link_parameters(pi, j));
    m.armature_kgm2(e) = static_cast<S>(pi(b + kIA) * u.inertia());
    m.coulomb_Nm(e) = static_cast<S>(pi(b + kFC) * u.torque());
    m.viscous_Nms_per_rad(e) = static_cast<S>(pi(b + kFV) * u.damping());
    m.stribeck_Nm(e) = static_cast<S>(pi(b + kFS) * u.torque());
    const Drive& dr = d.drives[j];
    m.stribeck_velocity_sq(e) = static_cast<S>(
        dr.stribeck_velocity_rad_s * dr.stribeck_velocity_rad_s * u.velocity() * u.velocity());
    m.smoothing_velocity_sq(e) = static_cast<S>(dr.sign_smoothing_rad_s * dr.sign_smoothing_rad_s *
                                                u.velocity() * u.velocity());
    m.inv_stribeck_velocity(e) = static_cast<S>(u.inverse_velocity() / dr.stribeck_velocity_rad_s);
    m.inv_smoothing_velocity(e) = static_cast<S>(u.inverse_velocity() / dr.sign_smoothing_rad_s);
  }
  m.gravity_m_s2 = (d.gravity_m_s2 * u.linear_acceleration()).cast<S>();
  m.input_limit_qd = (d.qd_max_rad_s * (kInputLimitQd * u.velocity())).cast<S>();
  m.input_limit_qdd = (d.qdd_max_rad_s2 * (kInputLimitQdd * u.acceleration())).cast<S>();
  return m;
}

template <typename S>
RneaModel<S> make_rnea_model(const Description& d) {
  return make_rnea_model<S>(d, standard_parameters(d));
}

// --- friction ---------------------------------------------------------------------------------

namespace rnea_detail {

// The three friction basis functions at one joint: Coulomb, viscous, breakaway excess.
template <typename S>
void friction_basis(const RneaModel<S>& m, Eigen::Index i, S qd, S& coulomb, S& viscous,
                    S& stribeck) {
  coulomb = math::friction_sign(qd, m.smoothing_velocity_sq(i), m.inv_smoothing_velocity(i));
  viscous = qd;
  stribeck =
      math::friction_bump(coulomb, qd, m.stribeck_velocity_sq(i), m.inv_stribeck_velocity(i));
}

}  // namespace rnea_detail

template <typename S>
S friction_torque(const RneaModel<S>& m, Eigen::Index i, S qd) {
  S c, v, s;
  rnea_detail::friction_basis(m, i, qd, c, v, s);
  return m.coulomb_Nm(i) * c + m.viscous_Nms_per_rad(i) * v + m.stribeck_Nm(i) * s;
}

// --- the generic recursion (full 3x3 rotations): the reference the DH one is tested against --

namespace rnea_detail {

template <typename S>
void set_rotations(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& q) {
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const S theta = q(static_cast<Eigen::Index>(i)) + m.kin.offset_rad[i];
    d.rot[i] =
        dh_rotation(m.kin.cos_alpha[i], m.kin.sin_alpha[i], math::cos(theta), math::sin(theta));
  }
}

// One RNEA pass on the rotations already in d.rot: returns n_i . z (no armature, no friction).
template <typename S>
void generic_pass(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& qd,
                  const JointVec<S>& qdd, const Vec3<S>& base_acc, JointVec<S>& tau) {
  Vec3<S> w_prev = Vec3<S>::Zero();
  Vec3<S> wd_prev = Vec3<S>::Zero();
  Vec3<S> vd_prev = base_acc;
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const Eigen::Index e = static_cast<Eigen::Index>(i);
    const Mat3<S>& r = d.rot[i];
    const Vec3<S>& p = m.kin.origin_m[i];
    const Vec3<S> w_in = r.transpose() * w_prev;
    d.w[i] = w_in;
    d.w[i].z() += qd(e);
    d.wd[i] = r.transpose() * wd_prev;
    // (R^T w_{i-1}) x (qd_i z) = qd_i (w_y, -w_x, 0)
    d.wd[i].x() += w_in.y() * qd(e);
    d.wd[i].y() -= w_in.x() * qd(e);
    d.wd[i].z() += qdd(e);
    d.vd[i] = r.transpose() * (wd_prev.cross(p) + w_prev.cross(w_prev.cross(p)) + vd_prev);
    const Vec3<S>& h = m.first_moment_kgm[i];
    const Mat3<S>& inertia = m.inertia_origin_kgm2[i];
    d.f[i] = m.mass_kg[i] * d.vd[i] + d.wd[i].cross(h) + d.w[i].cross(d.w[i].cross(h));
    d.n[i] = inertia * d.wd[i] + d.w[i].cross(inertia * d.w[i]) + h.cross(d.vd[i]);
    w_prev = d.w[i];
    wd_prev = d.wd[i];
    vd_prev = d.vd[i];
  }
  for (std::size_t k = kNumJoints; k-- > 0;) {
    if (k + 1 < kNumJoints) {
      const Mat3<S>& r = d.rot[k + 1];
      const Vec3<S> f_child = r * d.f[k + 1];
      d.n[k] += r * d.n[k + 1] + m.kin.origin_m[k + 1].cross(f_child);
      d.f[k] += f_child;
    }
    tau(static_cast<Eigen::Index>(k)) = d.n[k].z();
  }
}

}  // namespace rnea_detail

// The same functions on the generic recursion: no assumption on the DH table beyond Craig's
// convention. Kept as the reference for tests (and the regressor's kinematic chain).
namespace generic {

// tau = M(q) qdd + C(q, qd) qd + G(q) + F(qd)   (paper eq. 16; armature on the diagonal)
template <typename S>
const JointVec<S>& inverse_dynamics(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& q,
                                    const JointVec<S>& qd, const JointVec<S>& qdd) {
  rnea_detail::set_rotations(m, d, q);
  rnea_detail::generic_pass(m, d, qd, qdd, Vec3<S>(-m.gravity_m_s2), d.tau);
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(kNumJoints); ++i) {
    d.tau(i) += m.armature_kgm2(i) * qdd(i) + friction_torque(m, i, qd(i));
  }
  return d.tau;
}

// G(q)   (paper eq. 11)
template <typename S>
const JointVec<S>& gravity(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& q) {
  rnea_detail::set_rotations(m, d, q);
  rnea_detail::generic_pass(m, d, d.zero, d.zero, Vec3<S>(-m.gravity_m_s2), d.tau);
  return d.tau;
}

// C(q, qd) qd, centrifugal and Coriolis (diagnostic).
template <typename S>
const JointVec<S>& coriolis(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& q,
                            const JointVec<S>& qd) {
  rnea_detail::set_rotations(m, d, q);
  rnea_detail::generic_pass(m, d, qd, d.zero, Vec3<S>(Vec3<S>::Zero()), d.tau);
  return d.tau;
}

// M(q), armature included (diagnostic): one acceleration-only pass per column.
template <typename S>
const JointMat<S>& mass_matrix(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& q) {
  rnea_detail::set_rotations(m, d, q);
  JointVec<S> unit = JointVec<S>::Zero();
  for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(kNumJoints); ++j) {
    unit(j) = S(1);
    rnea_detail::generic_pass(m, d, d.zero, unit, Vec3<S>(Vec3<S>::Zero()), d.tau);
    d.mass.col(j) = d.tau;
    d.mass(j, j) += m.armature_kgm2(j);
    unit(j) = S(0);
  }
  return d.mass;
}

// The four terms of eq. 16 separately, from one sweep: three acceleration chains share the
// rotations and the velocity chain.
template <typename S>
const TorqueTerms<S>& inverse_dynamics_terms(const RneaModel<S>& m, RneaData<S>& d,
                                             const JointVec<S>& q, const JointVec<S>& qd,
                                             const JointVec<S>& qdd) {
  rnea_detail::set_rotations(m, d, q);
  Vec3<S> w_prev = Vec3<S>::Zero();
  Vec3<S> wd_a_prev = Vec3<S>::Zero(), vd_a_prev = Vec3<S>::Zero();
  Vec3<S> wd_c_prev = Vec3<S>::Zero(), vd_c_prev = Vec3<S>::Zero();
  Vec3<S> vd_g_prev = -m.gravity_m_s2;
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const Eigen::Index e = static_cast<Eigen::Index>(i);
    const Mat3<S>& r = d.rot[i];
    const Mat3<S> rt = r.transpose();
    const Vec3<S>& p = m.kin.origin_m[i];
    const Vec3<S>& h = m.first_moment_kgm[i];
    const Mat3<S>& inertia = m.inertia_origin_kgm2[i];
    const Vec3<S> w_in = rt * w_prev;
    d.w[i] = w_in;
    d.w[i].z() += qd(e);
    // qdd chain (no velocity).
    d.wd_a[i] = rt * wd_a_prev;
    d.wd_a[i].z() += qdd(e);
    d.vd_a[i] = rt * (wd_a_prev.cross(p) + vd_a_prev);
    // Velocity-product chain.
    d.wd_c[i] = rt * wd_c_prev;
    d.wd_c[i].x() += w_in.y() * qd(e);
    d.wd_c[i].y() -= w_in.x() * qd(e);
    d.vd_c[i] = rt * (wd_c_prev.cross(p) + w_prev.cross(w_prev.cross(p)) + vd_c_prev);
    // Gravity chain (no rotation rates).
    d.vd_g[i] = rt * vd_g_prev;
    const Vec3<S>& w = d.w[i];
    d.f_a[i] = m.mass_kg[i] * d.vd_a[i] + d.wd_a[i].cross(h);
    d.n_a[i] = inertia * d.wd_a[i] + h.cross(d.vd_a[i]);
    d.f_c[i] = m.mass_kg[i] * d.vd_c[i] + d.wd_c[i].cross(h) + w.cross(w.cross(h));
    d.n_c[i] = inertia * d.wd_c[i] + w.cross(inertia * w) + h.cross(d.vd_c[i]);
    d.f_g[i] = m.mass_kg[i] * d.vd_g[i];
    d.n_g[i] = h.cross(d.vd_g[i]);
    w_prev = w;
    wd_a_prev = d.wd_a[i];
    vd_a_prev = d.vd_a[i];
    wd_c_prev = d.wd_c[i];
    vd_c_prev = d.vd_c[i];
    vd_g_prev = d.vd_g[i];
  }
  for (std::size_t k = kNumJoints; k-- > 0;) {
    if (k + 1 < kNumJoints) {
      const Mat3<S>& r = d.rot[k + 1];
      const Vec3<S>& p = m.kin.origin_m[k + 1];
      const Vec3<S> fa = r * d.f_a[k + 1];
      const Vec3<S> fc = r * d.f_c[k + 1];
      const Vec3<S> fg = r * d.f_g[k + 1];
      d.n_a[k] += r * d.n_a[k + 1] + p.cross(fa);
      d.n_c[k] += r * d.n_c[k + 1] + p.cross(fc);
      d.n_g[k] += r * d.n_g[k + 1] + p.cross(fg);
      d.f_a[k] += fa;
      d.f_c[k] += fc;
      d.f_g[k] += fg;
    }
    const Eigen::Index e = static_cast<Eigen::Index>(k);
    d.terms.inertial(e) = d.n_a[k].z() + m.armature_kgm2(e) * qdd(e);
    d.terms.coriolis(e) = d.n_c[k].z();
    d.terms.gravity(e) = d.n_g[k].z();
    d.terms.friction(e) = friction_torque(m, e, qd(e));
  }
  d.terms.total = d.terms.inertial + d.terms.coriolis + d.terms.gravity + d.terms.friction;
  return d.terms;
}

}  // namespace generic

// --- recursion on the DH structure (the one every scalar runs) ---------------------------------

namespace rnea_detail {

// Which origin components a row has (robot/dh_structure.hpp): bit 0 x = a, bit 1 y = -+d
// (alpha = +-pi/2), bit 2 z = d (alpha = 0).
constexpr int origin_mask(const LinkShape& s) {
  return (s.has_a ? 1 : 0) | (s.has_d && s.twist != Twist::kZero ? 2 : 0) |
         (s.has_d && s.twist == Twist::kZero ? 4 : 0);
}

// R^T v = RotZ(theta)^T P^T v (four multiplies, two adds).
template <Twist T, typename S>
inline Vec3<S> rot_t(const Vec3<S>& v, S c, S s) {
  if constexpr (T == Twist::kZero) {
    return Vec3<S>(c * v.x() + s * v.y(), c * v.y() - s * v.x(), v.z());
  } else if constexpr (T == Twist::kMinus90) {  // P^T v = (vx, -vz, vy)
    return Vec3<S>(c * v.x() - s * v.z(), -(c * v.z()) - s * v.x(), v.y());
  } else {  // P^T v = (vx, vz, -vy)
    return Vec3<S>(c * v.x() + s * v.z(), c * v.z() - s * v.x(), -v.y());
  }
}

// R^T (0, 0, z).
template <Twist T, typename S>
inline Vec3<S> rot_t_z(S z, S c, S s) {
  if constexpr (T == Twist::kZero) {
    return Vec3<S>(S(0), S(0), z);
  } else if constexpr (T == Twist::kMinus90) {
    return Vec3<S>(-(s * z), -(c * z), S(0));
  } else {
    return Vec3<S>(s * z, c * z, S(0));
  }
}

// R v = P RotZ(theta) v.
template <Twist T, typename S>
inline Vec3<S> rot(const Vec3<S>& v, S c, S s) {
  const S ux = c * v.x() - s * v.y();
  const S uy = s * v.x() + c * v.y();
  if constexpr (T == Twist::kZero) {
    return Vec3<S>(ux, uy, v.z());
  } else if constexpr (T == Twist::kMinus90) {
    return Vec3<S>(ux, v.z(), -uy);
  } else {
    return Vec3<S>(ux, -v.z(), uy);
  }
}

// (R v) . z
template <Twist T, typename S>
inline S rot_z(const Vec3<S>& v, S c, S s) {
  if constexpr (T == Twist::kZero) {
    return v.z();
  } else if constexpr (T == Twist::kMinus90) {
    return -(s * v.x() + c * v.y());
  } else {
    return s * v.x() + c * v.y();
  }
}

// acc += a x p, p with the components of Mask only.
template <int Mask, typename S>
inline void add_a_cross_p(Vec3<S>& acc, const Vec3<S>& a, const Vec3<S>& p) {
  if constexpr (Mask == 1) {
    acc.y() += a.z() * p.x();
    acc.z() -= a.y() * p.x();
  } else if constexpr (Mask == 2) {
    acc.x() -= a.z() * p.y();
    acc.z() += a.x() * p.y();
  } else if constexpr (Mask == 4) {
    acc.x() += a.y() * p.z();
    acc.y() -= a.x() * p.z();
  } else if constexpr (Mask != 0) {
    acc += a.cross(p);
  }
}

// acc += p x b = acc - b x p.
template <int Mask, typename S>
inline void add_p_cross_b(Vec3<S>& acc, const Vec3<S>& p, const Vec3<S>& b) {
  if constexpr (Mask == 1) {
    acc.y() -= b.z() * p.x();
    acc.z() += b.y() * p.x();
  } else if constexpr (Mask == 2) {
    acc.x() += b.z() * p.y();
    acc.z() -= b.x() * p.y();
  } else if constexpr (Mask == 4) {
    acc.x() -= b.y() * p.z();
    acc.y() += b.x() * p.z();
  } else if constexpr (Mask != 0) {
    acc += p.cross(b);
  }
}

// acc += w x (w x p) = w (w . p) - p |w|^2, p along one axis k: p_k (w_k w - |w|^2 e_k).
template <int Mask, typename S>
inline void add_w_cross_w_cross_p(Vec3<S>& acc, const Vec3<S>& w, const Vec3<S>& p) {
  if constexpr (Mask == 1) {
    const S t = p.x() * w.x();
    acc.x() -= p.x() * (w.y() * w.y() + w.z() * w.z());
    acc.y() += t * w.y();
    acc.z() += t * w.z();
  } else if constexpr (Mask == 2) {
    const S t = p.y() * w.y();
    acc.x() += t * w.x();
    acc.y() -= p.y() * (w.x() * w.x() + w.z() * w.z());
    acc.z() += t * w.z();
  } else if constexpr (Mask == 4) {
    const S t = p.z() * w.z();
    acc.x() += t * w.x();
    acc.y() += t * w.y();
    acc.z() -= p.z() * (w.x() * w.x() + w.y() * w.y());
  } else if constexpr (Mask != 0) {
    acc += w.cross(w.cross(p));
  }
}

// Which inputs a pass carries; a term whose inputs are all zero is not computed (exact zeros).
template <bool Vel, bool Acc, bool Grav>
struct Inputs {
  static constexpr bool kVel = Vel;    // qd (velocity products)
  static constexpr bool kAcc = Acc;    // qdd
  static constexpr bool kGrav = Grav;  // base acceleration -g
  // wd_i is non-zero from link 1 on with qd or qdd.
  static constexpr bool wd_live(std::size_t i) { return i == 0 ? kAcc : (kVel || kAcc); }
  // vd_i: gravity, or an origin offset at or before row i that qd / qdd accelerates.
  static constexpr bool vd_live(std::size_t i) {
    if (kGrav)
      return true;
    if (!(kVel || kAcc))
      return false;
    for (std::size_t j = 1; j <= i; ++j) {
      if (origin_mask(kArmShape[j]) != 0)
        return true;
    }
    return false;
  }
};

template <typename S>
struct Chain {
  Vec3<S> w, wd, vd;  // of the previous link; link 0's w and wd are along z: w.z(), wd.z()
  S n0_z;             // link 0's own moment about its axis (the base needs n1 . z only)
};

// Outward step of link I: its velocity and accelerations from link I-1, then its wrench
// F_I = m vd + wd x h + w x (w x h), N_I = I wd + w x (I w) + h x vd into d.f[I], d.n[I].
template <std::size_t I, typename In, typename S>
inline void outward(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& qd,
                    const JointVec<S>& qdd, Chain<S>& ch) {
  constexpr LinkShape kShape = kArmShape[I];
  constexpr Twist kT = kShape.twist;
  constexpr bool kWd = In::wd_live(I);
  constexpr bool kVd = In::vd_live(I);
  [[maybe_unused]] constexpr Eigen::Index e = static_cast<Eigen::Index>(I);
  [[maybe_unused]] const S c = d.cos_theta[I];
  [[maybe_unused]] const S s = d.sin_theta[I];
  [[maybe_unused]] const Vec3<S>& h = m.first_moment_kgm[I];
  [[maybe_unused]] const Mat3<S>& inertia = m.inertia_origin_kgm2[I];
  if constexpr (I == 0) {
    // Base link: w = qd z, wd = qdd z (no parent motion), vd = R^T (-g); of its wrench only
    // n . z = Izz qdd + (h x vd) . z (w x (I w) has no z component for w along z).
    if constexpr (In::kGrav)
      ch.vd = rot_t<kT>(Vec3<S>(-m.gravity_m_s2), c, s);
    if constexpr (In::kVel)
      ch.w.z() = qd(e);
    if constexpr (In::kAcc)
      ch.wd.z() = qdd(e);
    if constexpr (In::kAcc && In::kGrav) {
      ch.n0_z = inertia(2, 2) * qdd(e) + (h.x() * ch.vd.y() - h.y() * ch.vd.x());
    } else if constexpr (In::kAcc) {
      ch.n0_z = inertia(2, 2) * qdd(e);
    } else if constexpr (In::kGrav) {
      ch.n0_z = h.x() * ch.vd.y() - h.y() * ch.vd.x();
    }
    return;
  } else {
    constexpr int kMask = origin_mask(kShape);
    [[maybe_unused]] const Vec3<S>& p = m.kin.origin_m[I];
    Vec3<S> w, wr, wd, vd;
    // Angular velocity: w = R^T w_prev + qd z (link 0's w is along z).
    if constexpr (In::kVel) {
      if constexpr (I == 1)
        wr = rot_t_z<kT>(ch.w.z(), c, s);
      else
        wr = rot_t<kT>(ch.w, c, s);
      w = wr;
      w.z() += qd(e);
    }
    // Angular acceleration: wd = R^T wd_prev + (R^T w_prev) x qd z + qdd z.
    if constexpr (kWd) {
      if constexpr (In::wd_live(I - 1)) {
        if constexpr (I == 1)
          wd = rot_t_z<kT>(ch.wd.z(), c, s);
        else
          wd = rot_t<kT>(ch.wd, c, s);
        if constexpr (In::kVel) {
          wd.x() += wr.y() * qd(e);
          wd.y() -= wr.x() * qd(e);
        }
      } else {
        // Only the velocity product (link 0's wd is zero without qdd).
        wd = Vec3<S>(wr.y() * qd(e), -(wr.x() * qd(e)), S(0));
      }
      if constexpr (In::kAcc)
        wd.z() += qdd(e);
    }
    // Linear acceleration of the origin: vd = R^T (vd_prev + wd_prev x p + w_prev x (w_prev x p)).
    if constexpr (kVd) {
      static_assert(I > 1 || kMask == 0, "J1's and J2's rows have no origin offset");
      if constexpr (In::vd_live(I - 1)) {
        Vec3<S> a = ch.vd;
        if constexpr (In::wd_live(I - 1))
          add_a_cross_p<kMask>(a, ch.wd, p);
        if constexpr (In::kVel)
          add_w_cross_w_cross_p<kMask>(a, ch.w, p);
        vd = rot_t<kT>(a, c, s);
      } else {
        // The first offset row that qd / qdd accelerate (wd_prev is live here).
        Vec3<S> a(S(0), S(0), S(0));
        add_a_cross_p<kMask>(a, ch.wd, p);
        if constexpr (In::kVel)
          add_w_cross_w_cross_p<kMask>(a, ch.w, p);
        vd = rot_t<kT>(a, c, s);
      }
    }
    // The link's wrench about its origin (link 1's force is never needed: J2's row has no
    // offset, so it adds nothing to n0 . z).
    constexpr bool kForce = I >= 2;
    Vec3<S>& f = d.f[I];
    Vec3<S>& n = d.n[I];
    if constexpr (kVd) {
      if constexpr (kForce)
        f = m.mass_kg[I] * vd;
      n = h.cross(vd);
      if constexpr (kWd) {
        if constexpr (kForce)
          f += wd.cross(h);
        n += inertia * wd;
      }
    } else if constexpr (kWd) {
      if constexpr (kForce)
        f = wd.cross(h);
      n = inertia * wd;
    } else {
      f.setZero();
      n.setZero();
    }
    if constexpr (In::kVel) {
      if constexpr (kForce)
        f += w.cross(w.cross(h));
      n += w.cross(inertia * w);
    }
    if constexpr (In::kVel)
      ch.w = w;
    if constexpr (kWd)
      ch.wd = wd;
    if constexpr (kVd)
      ch.vd = vd;
  }
}

// Inward step into link I: f_I = F_I + R f_{I+1}, n_I = N_I + R n_{I+1} + p x (R f_{I+1}),
// tau_I = n_I . z. Link 1's force is not needed (row 2 of J2 has no offset), link 0 only n . z.
template <std::size_t I, typename S>
inline void inward(const RneaModel<S>& m, RneaData<S>& d, const Chain<S>& ch, JointVec<S>& tau) {
  constexpr Eigen::Index e = static_cast<Eigen::Index>(I);
  (void)m;
  (void)ch;
  if constexpr (I + 1 == kNumJoints) {
    tau(e) = d.n[I].z();
  } else {
    constexpr LinkShape kChild = kArmShape[I + 1];
    constexpr Twist kT = kChild.twist;
    const S c = d.cos_theta[I + 1];
    const S s = d.sin_theta[I + 1];
    if constexpr (I == 0) {
      tau(e) = ch.n0_z + rot_z<kT>(d.n[1], c, s);
    } else {
      constexpr int kMask = origin_mask(kChild);
      const Vec3<S> fc = rot<kT>(d.f[I + 1], c, s);
      d.n[I] += rot<kT>(d.n[I + 1], c, s);
      add_p_cross_b<kMask>(d.n[I], m.kin.origin_m[I + 1], fc);
      if constexpr (I > 1)
        d.f[I] += fc;
      tau(e) = d.n[I].z();
    }
  }
}

template <typename In, typename S, std::size_t... I>
inline void dh_pass(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& qd,
                    const JointVec<S>& qdd, JointVec<S>& tau, std::index_sequence<I...>) {
  Chain<S> ch;
  ch.w.setZero();
  ch.wd.setZero();
  ch.vd.setZero();
  ch.n0_z = S(0);
  (outward<I, In>(m, d, qd, qdd, ch), ...);
  (inward<kNumJoints - 1 - I>(m, d, ch, tau), ...);
}

// One RNEA pass on the angles already in d.cos_theta / d.sin_theta: n_i . z (no armature, no
// friction). In says which of qd, qdd, gravity the pass carries (the others are zero).
template <typename In, typename S>
inline void pass(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& qd,
                 const JointVec<S>& qdd, JointVec<S>& tau) {
  dh_pass<In>(m, d, qd, qdd, tau, std::make_index_sequence<kNumJoints>{});
}

template <typename S>
inline void set_angles(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& q) {
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    math::sincos(q(static_cast<Eigen::Index>(i)) + m.kin.offset_rad[i], d.sin_theta[i],
                 d.cos_theta[i]);
  }
}

using Full = Inputs<true, true, true>;
using AccOnly = Inputs<false, true, false>;
using VelOnly = Inputs<true, false, false>;
using GravOnly = Inputs<false, false, true>;

}  // namespace rnea_detail

// tau = M(q) qdd + C(q, qd) qd + G(q) + F(qd)   (paper eq. 16; armature on the diagonal): one
// chain.
template <typename S>
const JointVec<S>& inverse_dynamics(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& q,
                                    const JointVec<S>& qd, const JointVec<S>& qdd) {
  rnea_detail::set_angles(m, d, q);
  rnea_detail::pass<rnea_detail::Full>(m, d, qd, qdd, d.tau);
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(kNumJoints); ++i) {
    d.tau(i) += m.armature_kgm2(i) * qdd(i) + friction_torque(m, i, qd(i));
  }
  return d.tau;
}

// G(q)   (paper eq. 11): the gravity chain alone (no rotation rates).
template <typename S>
const JointVec<S>& gravity(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& q) {
  rnea_detail::set_angles(m, d, q);
  rnea_detail::pass<rnea_detail::GravOnly>(m, d, d.zero, d.zero, d.tau);
  return d.tau;
}

// C(q, qd) qd, centrifugal and Coriolis (diagnostic).
template <typename S>
const JointVec<S>& coriolis(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& q,
                            const JointVec<S>& qd) {
  rnea_detail::set_angles(m, d, q);
  rnea_detail::pass<rnea_detail::VelOnly>(m, d, qd, d.zero, d.tau);
  return d.tau;
}

// M(q), armature included (diagnostic): one acceleration-only pass per column.
template <typename S>
const JointMat<S>& mass_matrix(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& q) {
  rnea_detail::set_angles(m, d, q);
  JointVec<S> unit = JointVec<S>::Zero();
  for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(kNumJoints); ++j) {
    unit(j) = S(1);
    rnea_detail::pass<rnea_detail::AccOnly>(m, d, d.zero, unit, d.tau);
    d.mass.col(j) = d.tau;
    d.mass(j, j) += m.armature_kgm2(j);
    unit(j) = S(0);
  }
  return d.mass;
}

// The four terms of eq. 16 separately: three passes (qdd only, velocity products only, gravity
// only; the recursion is linear in each) on one set of link angles. About three times the one
// chain: the tick runs inverse_dynamics(), this is for diagnostics and logs.
template <typename S>
const TorqueTerms<S>& inverse_dynamics_terms(const RneaModel<S>& m, RneaData<S>& d,
                                             const JointVec<S>& q, const JointVec<S>& qd,
                                             const JointVec<S>& qdd) {
  rnea_detail::set_angles(m, d, q);
  rnea_detail::pass<rnea_detail::AccOnly>(m, d, d.zero, qdd, d.terms.inertial);
  rnea_detail::pass<rnea_detail::VelOnly>(m, d, qd, d.zero, d.terms.coriolis);
  rnea_detail::pass<rnea_detail::GravOnly>(m, d, d.zero, d.zero, d.terms.gravity);
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(kNumJoints); ++i) {
    d.terms.inertial(i) += m.armature_kgm2(i) * qdd(i);
    d.terms.friction(i) = friction_torque(m, i, qd(i));
  }
  d.terms.total = d.terms.inertial + d.terms.coriolis + d.terms.gravity + d.terms.friction;
  return d.terms;
}

// --- regressor --------------------------------------------------------------------------------

// tau = Y(q, qd, qdd) pi with pi laid out as standard_parameters(). Uses the full chain in
// d.w / d.wd / d.vd; each link's wrench is linear in its 10 parameters and is carried inward to
// every joint at or below it.
template <typename S>
void regressor(const RneaModel<S>& m, RneaData<S>& d, const JointVec<S>& q, const JointVec<S>& qd,
               const JointVec<S>& qdd, Regressor<S>& y) {
  rnea_detail::set_rotations(m, d, q);
  // Kinematic chain only (wrenches from pass() are discarded).
  rnea_detail::generic_pass(m, d, qd, qdd, Vec3<S>(-m.gravity_m_s2), d.tau);
  y.setZero();
  using Block = Eigen::Matrix<S, 3, 10>;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const Vec3<S>& w = d.w[j];
    const Vec3<S>& wd = d.wd[j];
    const Vec3<S>& vd = d.vd[j];
    Block af = Block::Zero();  // force on link j per parameter
    Block an = Block::Zero();  // moment about origin j per parameter
    // Inertia entries: n = E wd + w x (E w) for each symmetric basis matrix E.
    const int idx[6][2] = {{0, 0}, {0, 1}, {0, 2}, {1, 1}, {1, 2}, {2, 2}};
    for (int k = 0; k < 6; ++k) {
      Mat3<S> basis = Mat3<S>::Zero();
      basis(idx[k][0], idx[k][1]) = S(1);
      basis(idx[k][1], idx[k][0]) = S(1);
      an.col(k) = basis * wd + w.cross(basis * w);
    }
    // First moment: f = wd x h + w x (w x h), n = h x vd.
    for (int k = 0; k < 3; ++k) {
      Vec3<S> unit = Vec3<S>::Zero();
      unit(k) = S(1);
      af.col(kMX + k) = wd.cross(unit) + w.cross(w.cross(unit));
      an.col(kMX + k) = unit.cross(vd);
    }
    af.col(kM) = vd;
    // Carry link j's wrench inward to joints j, j-1, ..., 0.
    for (std::size_t i = j + 1; i-- > 0;) {
      const Eigen::Index row = static_cast<Eigen::Index>(i);
      y.template block<1, 10>(row, static_cast<Eigen::Index>(j) * kParamsPerJoint) = an.row(2);
      if (i > 0) {
        const Mat3<S>& r = d.rot[i];
        const Vec3<S>& p = m.kin.origin_m[i];
        const Block f_parent = r * af;
        Block n_parent = r * an;
        for (int k = 0; k < 10; ++k) {
          n_parent.col(k) += p.cross(Vec3<S>(f_parent.col(k)));
        }
        af = f_parent;
        an = n_parent;
      }
    }
    const Eigen::Index e = static_cast<Eigen::Index>(j);
    const Eigen::Index b = e * kParamsPerJoint;
    S c, v, s;
    rnea_detail::friction_basis(m, e, qd(e), c, v, s);
    y(e, b + kIA) = qdd(e);
    y(e, b + kFC) = c;
    y(e, b + kFV) = v;
    y(e, b + kFS) = s;
  }
}

}  // namespace ffdrive::robot
