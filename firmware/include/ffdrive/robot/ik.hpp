#pragma once
// Analytic inverse kinematics of the spherical-wrist arm (double precision; it runs once per
// interpolation point, not inside the dynamics) and Table 2's Euler-angle convention.
//
// API
//   enum class IkStatus : std::uint8_t { kOk, kUnreachable, kSingular, kOutOfLimits };
//   IkStatus ik_all(const Description&, const Pose<double>& tool,
//                   std::array<JointVec<double>, 8>& out, int& n)
//       every solution inside Table 1 (at most 8: shoulder front/back x elbow x wrist flip);
//       where a joint has several 2*pi aliases inside its range (J4 +-185 deg, J6 +-360 deg)
//       the one nearest zero is returned
//   IkStatus ik_nearest(const Description&, const Pose<double>& tool,
//                       const JointVec<double>& q_near, JointVec<double>& q_out)
//       the solution nearest q_near (Euclidean in joint space) over all branches and all
//       in-range aliases of every joint
//   Mat3<double> euler_to_rotation(alpha, beta, gamma)     Table 2: R = Rz(a) Ry(b) Rx(c)
//   void rotation_to_euler(R, alpha, beta, gamma)          its inverse (beta in [-pi/2, pi/2])
//   Pose<double> teach_pose(x_mm, y_mm, z_mm, a_deg, b_deg, c_deg)   a Table 2 row as a Pose
//
// Errors are codes, never NaN: kUnreachable (the wrist centre is outside the annulus the upper
// arm and forearm can reach), kSingular (the wrist centre on the J1 axis, the elbow exactly
// straight or folded, or J5 = 0 in any of the four arm branches: a one-parameter family of
// solutions; conservative on purpose, so a trajectory never silently jumps to another branch
// at a singularity), kOutOfLimits (solutions exist but none inside Table 1). On any error `n`
// is 0 and q_out is left unchanged. Thresholds: kShoulderSingular_m, kElbowSingular,
// kWristSingular below.
//
// Geometry (Craig DH, see description.hpp): the wrist centre is
//   w = p_tool - (d6 + tool) z6.
// With a1 = d2 = d3 = 0 it lies in the plane of J1: theta1 = atan2(wy, wx) (or + pi, reaching
// back over the top). In that plane, with rho = +-sqrt(wx^2 + wy^2), z = wz:
//   rho = a2 cos(t2) - d4 sin(t2 + t3),  z = -a2 sin(t2) - d4 cos(t2 + t3)
//   rho^2 + z^2 = a2^2 + d4^2 - 2 a2 d4 sin(t3)
// gives two elbow solutions t3 and then t2. The wrist rotation R36 = R03^T R06 factors as
//   R36 RotX(+90 deg) = RotY(t4) RotZ(t5) RotY(t6)
// because alpha3, alpha4, alpha5 = -90, +90, -90 deg: a Y-Z-Y Euler triple with two solutions.

#include <array>
#include <cstddef>
#include <cstdint>

#include "ffdrive/math.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/kinematics.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::robot {

enum class IkStatus : std::uint8_t { kOk, kUnreachable, kSingular, kOutOfLimits };

inline constexpr int kMaxIkSolutions = 8;

namespace ik_detail {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kTwoPi = 2.0 * kPi;
// Wrist centre closer than this to the J1 axis: theta1 undefined (shoulder singularity).
inline constexpr double kShoulderSingular_m = 1e-9;
// |sin t3| this close to 1: elbow straight or folded, the two elbow branches merge.
inline constexpr double kElbowSingular = 1e-12;
// |sin t5| below this: wrist straight, t4 and t6 only defined as a sum.
inline constexpr double kWristSingular = 1e-9;
// Joint-limit slack so a pose produced by FK at exactly a limit is still accepted.
inline constexpr double kLimitSlack_rad = 1e-10;

inline Mat3<double> rot_x(double a) {
  Mat3<double> r;
  const double c = math::cos(a), s = math::sin(a);
  r << 1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c;
  return r;
}
inline Mat3<double> rot_y(double a) {
  Mat3<double> r;
  const double c = math::cos(a), s = math::sin(a);
  r << c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c;
  return r;
}
inline Mat3<double> rot_z(double a) {
  Mat3<double> r;
  const double c = math::cos(a), s = math::sin(a);
  r << c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0;
  return r;
}

// Wrap to (-pi, pi].
inline double wrap(double a) {
  while (a > kPi) {
    a -= kTwoPi;
  }
  while (a <= -kPi) {
    a += kTwoPi;
  }
  return a;
}

// The 2*pi aliases of angle `a` inside [lo, hi] (at most 3 for a 720 deg range).
inline int aliases(double a, double lo, double hi, std::array<double, 3>& out) {
  int n = 0;
  const double base = wrap(a);
  for (int k = -2; k <= 2; ++k) {
    const double v = base + kTwoPi * static_cast<double>(k);
    if (v >= lo - kLimitSlack_rad && v <= hi + kLimitSlack_rad && n < 3) {
      out[static_cast<std::size_t>(n++)] = v < lo ? lo : (v > hi ? hi : v);  // slack only
    }
  }
  return n;
}

// All branches in DH angles theta (not yet joint angles). Returns kOk with up to 8 branches.
inline IkStatus branches(const Description& d, const Pose<double>& tool,
                         std::array<JointVec<double>, kMaxIkSolutions>& theta, int& n) {
  n = 0;
  const double a2 = d.dh[2].a_m;
  const double d4 = d.dh[3].d_m;
  const double flange = d.dh[5].d_m + d.tool_m;
  const Vec3<double> w = tool.p - flange * tool.R.col(2);
  const double rho = math::sqrt(w.x() * w.x() + w.y() * w.y());
  const double k = (a2 * a2 + d4 * d4 - rho * rho - w.z() * w.z()) / (2.0 * a2 * d4);
  if (k > 1.0 + kElbowSingular || k < -1.0 - kElbowSingular) {
    return IkStatus::kUnreachable;
  }
  if (rho < kShoulderSingular_m) {
    return IkStatus::kSingular;
  }
  if (k > 1.0 - kElbowSingular || k < -1.0 + kElbowSingular) {
    return IkStatus::kSingular;
  }
  const KinematicModel<double> km = make_kinematic_model<double>(d);
  const double t1_front = math::atan2(w.y(), w.x());
  const double s3 = k;
  const double c3_abs = math::sqrt(1.0 - k * k);
  for (int shoulder = 0; shoulder < 2; ++shoulder) {
    const double t1 = shoulder == 0 ? t1_front : t1_front + kPi;
    const double r = shoulder == 0 ? rho : -rho;  // wrist along +x1 or -x1
    for (int elbow = 0; elbow < 2; ++elbow) {
      const double c3 = elbow == 0 ? c3_abs : -c3_abs;
      const double t3 = math::atan2(s3, c3);
      const double A = a2 - d4 * s3;
      const double B = d4 * c3;
      // [A -B; B A] [c2; s2] = [r; -z], determinant A^2 + B^2 = |w|^2 > 0 (not folded).
      const double det = A * A + B * B;
      const double c2 = (A * r - B * w.z()) / det;
      const double s2 = (-B * r - A * w.z()) / det;
      const double t2 = math::atan2(s2, c2);
      // Orientation of frame 3 from the first three joints (offsets included in theta).
      JointVec<double> qa = JointVec<double>::Zero();
      qa(0) = t1 - km.offset_rad[0];
      qa(1) = t2 - km.offset_rad[1];
      qa(2) = t3 - km.offset_rad[2];
      Mat3<double> r03 = Mat3<double>::Identity();
      for (std::size_t i = 0; i < 3; ++i) {
        r03 = r03 * joint_transform(km, i, qa(static_cast<Eigen::Index>(i))).R;
      }
      const Mat3<double> m = r03.transpose() * tool.R * rot_x(kPi / 2.0);
      const double s5_abs = math::sqrt(m(1, 0) * m(1, 0) + m(1, 2) * m(1, 2));
      if (s5_abs < kWristSingular) {
        n = 0;
        return IkStatus::kSingular;
      }
      for (int flip = 0; flip < 2; ++flip) {
        const double s5 = flip == 0 ? s5_abs : -s5_abs;
        JointVec<double> t;
        t(0) = t1;
        t(1) = t2;
        t(2) = t3;
        t(3) = math::atan2(m(2, 1) / s5, -m(0, 1) / s5);
        t(4) = math::atan2(s5, m(1, 1));
        t(5) = math::atan2(m(1, 2) / s5, m(1, 0) / s5);
        theta[static_cast<std::size_t>(n++)] = t;
      }
    }
  }
  return IkStatus::kOk;
}

}  // namespace ik_detail

// Table 2's convention: fixed X-Y-Z (= moving Z-Y-X), R = Rz(alpha) Ry(beta) Rx(gamma).
inline Mat3<double> euler_to_rotation(double alpha_rad, double beta_rad, double gamma_rad) {
  return ik_detail::rot_z(alpha_rad) * ik_detail::rot_y(beta_rad) * ik_detail::rot_x(gamma_rad);
}

inline void rotation_to_euler(const Mat3<double>& r, double& alpha_rad, double& beta_rad,
                              double& gamma_rad) {
  beta_rad = math::atan2(-r(2, 0), math::sqrt(r(0, 0) * r(0, 0) + r(1, 0) * r(1, 0)));
  alpha_rad = math::atan2(r(1, 0), r(0, 0));
  gamma_rad = math::atan2(r(2, 1), r(2, 2));
}

// A Table 2 row (mm, degrees) as a tool pose in frame 0 (m, rotation matrix).
inline Pose<double> teach_pose(double x_mm, double y_mm, double z_mm, double alpha_deg,
                               double beta_deg, double gamma_deg) {
  constexpr double kDegToRad = ik_detail::kPi / 180.0;
  return Pose<double>{
      euler_to_rotation(alpha_deg * kDegToRad, beta_deg * kDegToRad, gamma_deg * kDegToRad),
      Vec3<double>(x_mm * 1e-3, y_mm * 1e-3, z_mm * 1e-3)};
}

// Every solution inside Table 1 (the in-range alias nearest zero for each joint).
inline IkStatus ik_all(const Description& d, const Pose<double>& tool,
                       std::array<JointVec<double>, kMaxIkSolutions>& out, int& n) {
  n = 0;
  std::array<JointVec<double>, kMaxIkSolutions> theta;
  int nb = 0;
  const IkStatus st = ik_detail::branches(d, tool, theta, nb);
  if (st != IkStatus::kOk) {
    return st;
  }
  for (int b = 0; b < nb; ++b) {
    JointVec<double> q;
    bool ok = true;
    for (std::size_t i = 0; i < kNumJoints && ok; ++i) {
      const Eigen::Index e = static_cast<Eigen::Index>(i);
      std::array<double, 3> al{};
      const int na = ik_detail::aliases(theta[static_cast<std::size_t>(b)](e) - d.dh[i].offset_rad,
                                        d.q_min_rad(e), d.q_max_rad(e), al);
      if (na == 0) {
        ok = false;
        break;
      }
      double best = al[0];
      for (int k = 1; k < na; ++k) {
        if (math::abs(al[static_cast<std::size_t>(k)]) < math::abs(best)) {
          best = al[static_cast<std::size_t>(k)];
        }
      }
      q(e) = best;
    }
    if (ok) {
      out[static_cast<std::size_t>(n++)] = q;
    }
  }
  return n > 0 ? IkStatus::kOk : IkStatus::kOutOfLimits;
}

// The solution nearest q_near over all branches and all in-range aliases.
inline IkStatus ik_nearest(const Description& d, const Pose<double>& tool,
                           const JointVec<double>& q_near, JointVec<double>& q_out) {
  std::array<JointVec<double>, kMaxIkSolutions> theta;
  int nb = 0;
  const IkStatus st = ik_detail::branches(d, tool, theta, nb);
  if (st != IkStatus::kOk) {
    return st;
  }
  bool found = false;
  double best_cost = 0.0;
  JointVec<double> best = q_near;
  for (int b = 0; b < nb; ++b) {
    JointVec<double> q;
    bool ok = true;
    double cost = 0.0;
    // Joints are independent in the cost (sum of squares), so pick each joint's nearest alias.
    for (std::size_t i = 0; i < kNumJoints && ok; ++i) {
      const Eigen::Index e = static_cast<Eigen::Index>(i);
      std::array<double, 3> al{};
      const int na = ik_detail::aliases(theta[static_cast<std::size_t>(b)](e) - d.dh[i].offset_rad,
                                        d.q_min_rad(e), d.q_max_rad(e), al);
      if (na == 0) {
        ok = false;
        break;
      }
      double v = al[0];
      for (int k = 1; k < na; ++k) {
        if (math::abs(al[static_cast<std::size_t>(k)] - q_near(e)) < math::abs(v - q_near(e))) {
          v = al[static_cast<std::size_t>(k)];
        }
      }
      q(e) = v;
      cost += (v - q_near(e)) * (v - q_near(e));
    }
    if (ok && (!found || cost < best_cost)) {
      found = true;
      best_cost = cost;
      best = q;
    }
  }
  if (!found) {
    return IkStatus::kOutOfLimits;
  }
  q_out = best;
  return IkStatus::kOk;
}

}  // namespace ffdrive::robot
