#pragma once
// Forward kinematics and the geometric Jacobian of the arm, templated on the scalar S.
//
// API
//   template <class S> struct Pose { Mat3<S> R; Vec3<S> p; };      frame pose in frame 0
//   template <class S> struct KinematicModel;                      constant DH terms in S
//   KinematicModel<S> make_kinematic_model<S>(const Description&)
//   Pose<S> joint_transform(const KinematicModel<S>&, i, q_i)      frame i -> frame i+1 (0-based)
//   Pose<S> forward_kinematics(const KinematicModel<S>&, q, std::array<Pose<S>, 6>* frames)
//       tool centre pose in frame 0; optionally the link frames 1..6 (index 0..5) in frame 0
//   Jacobian<S> jacobian(const KinematicModel<S>&, q)
//       geometric Jacobian of the tool centre point in frame 0: rows 0-2 linear velocity,
//       rows 3-5 angular velocity, so [v; w] = J qd
//   forward_kinematics(const Description&, q[, frames]), jacobian(const Description&, q)
//       double convenience overloads (build the model on the fly)
//
// Craig's modified DH (see description.hpp): T(i-1,i) = RotX(alpha) TransX(a) RotZ(theta)
// TransZ(d). Because RotX(alpha) TransX(a) = TransX(a) RotX(alpha), the origin of frame i in
// frame i-1 is (a, -sin(alpha) d, cos(alpha) d): constant, precomputed in the model.

#include <Eigen/Geometry>  // cross products
#include <array>
#include <cstddef>

#include "ffdrive/math.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::robot {

template <typename S>
struct Pose {
  Mat3<S> R;
  Vec3<S> p;
};

template <typename S>
using Jacobian = Eigen::Matrix<S, 6, static_cast<int>(kNumJoints)>;

template <typename S>
struct KinematicModel {
  std::array<S, kNumJoints> cos_alpha, sin_alpha;  // of alpha_{i-1}
  std::array<Vec3<S>, kNumJoints> origin_m;        // origin of frame i in frame i-1
  std::array<S, kNumJoints> offset_rad;            // theta_i = q_i + offset_i
  S tool_m;                                        // flange -> tool centre, along z6
};

template <typename S>
KinematicModel<S> make_kinematic_model(const Description& d) {
  KinematicModel<S> m{};
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const DhRow& r = d.dh[i];
    const double ca = std::cos(r.alpha_rad);
    const double sa = std::sin(r.alpha_rad);
    m.cos_alpha[i] = static_cast<S>(ca);
    m.sin_alpha[i] = static_cast<S>(sa);
    m.origin_m[i] =
        Vec3<S>(static_cast<S>(r.a_m), static_cast<S>(-sa * r.d_m), static_cast<S>(ca * r.d_m));
    m.offset_rad[i] = static_cast<S>(r.offset_rad);
  }
  m.tool_m = static_cast<S>(d.tool_m);
  return m;
}

// Rotation RotX(alpha) RotZ(theta) from (cos, sin) pairs.
template <typename S>
Mat3<S> dh_rotation(S ca, S sa, S ct, S st) {
  Mat3<S> r;
  r << ct, -st, S(0), ca * st, ca * ct, -sa, sa * st, sa * ct, ca;
  return r;
}

// Transform from frame i to frame i+1 (0-based joint index i) at joint angle q_i.
template <typename S>
Pose<S> joint_transform(const KinematicModel<S>& m, std::size_t i, S q_i) {
  const S theta = q_i + m.offset_rad[i];
  return Pose<S>{dh_rotation(m.cos_alpha[i], m.sin_alpha[i], math::cos(theta), math::sin(theta)),
                 m.origin_m[i]};
}

template <typename S>
Pose<S> compose(const Pose<S>& a, const Pose<S>& b) {
  return Pose<S>{a.R * b.R, a.p + a.R * b.p};
}

// Tool centre pose in frame 0; optionally every link frame (index i = frame i+1) in frame 0.
template <typename S>
Pose<S> forward_kinematics(const KinematicModel<S>& m, const JointVec<S>& q,
                           std::array<Pose<S>, kNumJoints>* frames = nullptr) {
  Pose<S> t{Mat3<S>::Identity(), Vec3<S>::Zero()};
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    t = compose(t, joint_transform(m, i, q(static_cast<Eigen::Index>(i))));
    if (frames != nullptr) {
      (*frames)[i] = t;
    }
  }
  t.p += t.R.col(2) * m.tool_m;
  return t;
}

// Geometric Jacobian of the tool centre point, [v; w] = J qd, both in frame 0.
template <typename S>
Jacobian<S> jacobian(const KinematicModel<S>& m, const JointVec<S>& q) {
  std::array<Pose<S>, kNumJoints> frames;
  const Pose<S> tool = forward_kinematics(m, q, &frames);
  Jacobian<S> j;
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const Vec3<S> z = frames[i].R.col(2);
    const Eigen::Index c = static_cast<Eigen::Index>(i);
    j.template block<3, 1>(0, c) = z.cross(tool.p - frames[i].p);
    j.template block<3, 1>(3, c) = z;
  }
  return j;
}

inline Pose<double> forward_kinematics(const Description& d, const JointVec<double>& q,
                                       std::array<Pose<double>, kNumJoints>* frames = nullptr) {
  return forward_kinematics(make_kinematic_model<double>(d), q, frames);
}

inline Jacobian<double> jacobian(const Description& d, const JointVec<double>& q) {
  return jacobian(make_kinematic_model<double>(d), q);
}

}  // namespace ffdrive::robot
