#pragma once
// The DH structure of the arm, fixed at compile time: what the RNEA (robot/rnea.hpp) is written
// for. Lengths, masses, inertias, friction and rotor inertia stay run-time values; what is fixed
// is which twists alpha_{i-1} the rows have and which origin terms are zero.
//
// API
//   enum class Twist { kZero, kPlus90, kMinus90 }           alpha_{i-1} in {0, +pi/2, -pi/2}
//   struct LinkShape { twist, has_a, has_d }                one row: twist, a_{i-1} != 0, d_i != 0
//   inline constexpr std::array<LinkShape, 6> kArmShape     this arm (Craig's modified DH rows)
//   DhCheck check_dh_structure(const std::array<DhRow, 6>&) constexpr: the first row that breaks
//       the structure and how (kOk when none); check_dh_structure(const Description&)
//   const char* to_string(DhError)
//
// With alpha in {0, +-pi/2}, R(i-1,i) = RotX(alpha) RotZ(theta) is a signed permutation of the
// axes times a 2-D rotation about z, so R v and R^T v take four multiplies and two adds:
//   R^T v = RotZ(theta)^T P^T v,  R v = P RotZ(theta) v,  P = RotX(alpha):
//   alpha = 0: P v = v;  alpha = -pi/2: P v = (vx, vz, -vy);  alpha = +pi/2: P v = (vx, -vz, vy).
// The origin of frame i in frame i-1 is (a, -sin(alpha) d, cos(alpha) d): with the twists above,
// x = a, and d lands on y (-+d for alpha = +-pi/2) or on z (alpha = 0); the other terms are zero
// and are not computed.
//
// This arm (paper: a1 = a3 = d3 = 0, a2 = d4; docs/robot-model.md): rows J1..J6 have the twists
// 0, -90, 0, -90, +90, -90 deg and only a2, d4, d6 non-zero. J1's row has no origin offset and
// no twist, so the base link needs nothing but n1 . z. A description that breaks this (another
// twist, or a length where the structure has none) is refused: at compile time for the nominal
// table (static_assert below), at start-up for any other (make_rnea_model traps,
// docs/robot-model.md).

#include <array>
#include <cstdint>

#include "ffdrive/robot/description.hpp"

namespace ffdrive::robot {

enum class Twist : std::int8_t { kZero = 0, kPlus90 = 1, kMinus90 = -1 };

struct LinkShape {
  Twist twist;  // alpha_{i-1}
  bool has_a;   // a_{i-1} != 0 (along x_{i-1})
  bool has_d;   // d_i != 0 (along z_i)
};

inline constexpr std::array<LinkShape, kNumJoints> kArmShape = {
    LinkShape{Twist::kZero, false, false},     // J1: a0 = d1 = 0
    LinkShape{Twist::kMinus90, false, false},  // J2: a1 = d2 = 0
    LinkShape{Twist::kZero, true, false},      // J3: a2, d3 = 0
    LinkShape{Twist::kMinus90, false, true},   // J4: a3 = 0, d4
    LinkShape{Twist::kPlus90, false, false},   // J5: a4 = d5 = 0
    LinkShape{Twist::kMinus90, false, true}};  // J6: a5 = 0, d6

// The base link's simplification needs J1's row without twist terms in its origin (it has
// none at all) and J2's origin zero (n1 . z then takes no force of link 2).
static_assert(!kArmShape[0].has_a && !kArmShape[0].has_d && !kArmShape[1].has_a &&
                  !kArmShape[1].has_d,
              "the base link's n1 . z assumes the first two origins at zero");

enum class DhError : std::uint8_t {
  kOk,
  kTwist,      // alpha_{i-1} is not the structure's 0 / +pi/2 / -pi/2
  kLengthA,    // a_{i-1} is not zero where the structure has none
  kLengthD,    // d_i is not zero where the structure has none
  kNotFinite,  // a length or twist is NaN or infinite
};

struct DhCheck {
  DhError error = DhError::kOk;
  std::size_t row = 0;  // 0-based row (joint) of the first break
};

namespace dh_detail {

inline constexpr double kHalfPi = 1.57079632679489661923;
// A twist written as -90.0 * kDeg differs from -pi/2 in the last bits at most.
inline constexpr double kTwistTolerance_rad = 1e-12;

constexpr double twist_rad(Twist t) {
  return t == Twist::kZero ? 0.0 : (t == Twist::kPlus90 ? kHalfPi : -kHalfPi);
}
constexpr bool finite(double x) {
  return x == x && x - x == 0.0;
}
constexpr bool near(double x, double target, double tol) {
  return x - target <= tol && target - x <= tol;
}

}  // namespace dh_detail

constexpr DhCheck check_dh_structure(const std::array<DhRow, kNumJoints>& dh) {
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const DhRow& r = dh[i];
    const LinkShape& s = kArmShape[i];
    if (!dh_detail::finite(r.a_m) || !dh_detail::finite(r.alpha_rad) || !dh_detail::finite(r.d_m) ||
        !dh_detail::finite(r.offset_rad))
      return DhCheck{DhError::kNotFinite, i};
    if (!dh_detail::near(r.alpha_rad, dh_detail::twist_rad(s.twist),
                         dh_detail::kTwistTolerance_rad))
      return DhCheck{DhError::kTwist, i};
    if (!s.has_a && r.a_m != 0.0)
      return DhCheck{DhError::kLengthA, i};
    if (!s.has_d && r.d_m != 0.0)
      return DhCheck{DhError::kLengthD, i};
  }
  return DhCheck{};
}

inline DhCheck check_dh_structure(const Description& d) {
  return check_dh_structure(d.dh);
}

constexpr const char* to_string(DhError e) {
  switch (e) {
    case DhError::kOk:
      return "ok";
    case DhError::kTwist:
      return "twist alpha not the compiled 0 / +90 / -90 deg";
    case DhError::kLengthA:
      return "a non-zero where the compiled structure has none";
    case DhError::kLengthD:
      return "d non-zero where the compiled structure has none";
    case DhError::kNotFinite:
      return "DH entry not finite";
  }
  return "?";
}

static_assert(check_dh_structure(detail::kNominalDh).error == DhError::kOk,
              "the nominal DH table breaks the structure the RNEA is compiled for (kArmShape)");

}  // namespace ffdrive::robot
