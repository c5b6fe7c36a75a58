#pragma once
// Scalar math seam of the core. Every numeric routine templated on the scalar S calls
// trigonometry and roots through these names, so a fixed-point type only has to add overloads
// in this namespace (declared before the template code that uses them is included: qualified
// calls are looked up at the template's definition) and the dynamics code stays unchanged.
//
//   ffdrive::math::sin(x), cos(x), sqrt(x), atan2(y, x), abs(x), sincos(x, s, c)
//   ffdrive::math::friction_sign(qd, eps_sq, inv_eps), friction_bump(c, qd, vs_sq, inv_vs)
//
// The generic versions below forward to <cmath> for float and double; the fixed-point
// overloads come with fixed/fixed_math.hpp (Q31.32) and fixed/q16_math.hpp (Q15.16), included
// here so that every template sees them wherever it is instantiated.

#include <cmath>
#include <type_traits>

#include "ffdrive/fixed/fixed_math.hpp"
#include "ffdrive/fixed/q16_math.hpp"

namespace ffdrive::math {

// Plain enable_if rather than a concept: host files that include Simbody compile as C++17.
template <typename S>
using StdFloat = std::enable_if_t<std::is_floating_point_v<S>, S>;

template <typename S>
inline StdFloat<S> sin(S x) {
  return std::sin(x);
}
template <typename S>
inline StdFloat<S> cos(S x) {
  return std::cos(x);
}
template <typename S>
inline StdFloat<S> sqrt(S x) {
  return std::sqrt(x);
}
template <typename S>
inline StdFloat<S> atan2(S y, S x) {
  return std::atan2(y, x);
}
template <typename S>
inline StdFloat<S> abs(S x) {
  return std::abs(x);
}

// The friction's smooth sign qd / sqrt(qd² + eps²) and breakaway bump c vs² / (qd² + vs²)
// (robot/rnea.hpp). The model holds both forms of the widths, and each scalar takes the one it
// computes well: floating point and Q31.32 the squares (these formulas, term for term), Q15.16
// the inverses (x / sqrt(1 + x²) and 1 / (1 + x²) of x = qd / width, no division in the tick).
template <typename S>
inline StdFloat<S> friction_sign(S qd, S eps_sq, S /*inv_eps*/) {
  return qd / std::sqrt(qd * qd + eps_sq);
}
template <typename S>
inline StdFloat<S> friction_bump(S c, S qd, S vs_sq, S /*inv_vs*/) {
  return c * vs_sq / (qd * qd + vs_sq);
}

// x · c for a set-up constant c (the tick's T/2, T²/8, ...). Floating point and Q31.32 hold c in
// S and multiply (x * c); Q15.16 holds it as a mantissa with its own shift (fixed/q16.hpp), since
// T/2 would be 0.7 % off and T²/8 zero in the format itself.
template <typename S>
class Factor {
 public:
  explicit Factor(double c) : c_(S(c)) {}
  S times(S x) const { return x * c_; }

 private:
  S c_;
};
template <>
class Factor<fixed::Q16> {
 public:
  explicit Factor(double c) : c_(c) {}
  fixed::Q16 times(fixed::Q16 x) const { return fixed::Q16::from_raw(c_.apply(x.raw(), 0)); }

 private:
  fixed::q16_detail::Mantissa c_;
};

// x / d for a divisor fixed at set-up (the gear ratio on the way to the motor): floating point
// and Q31.32 divide (as before); Q15.16 multiplies by the reciprocal, formed once in double, so
// the tick has no division.
template <typename S>
class Divisor {
 public:
  Divisor() = default;
  explicit Divisor(S d) : d_(d) {}
  S divide(S x) const { return x / d_; }

 private:
  S d_ = S(1);
};
template <>
class Divisor<fixed::Q16> {
 public:
  Divisor() : inv_(1.0) {}
  explicit Divisor(fixed::Q16 d) : inv_(1.0 / d.to_double()) {}
  fixed::Q16 divide(fixed::Q16 x) const { return fixed::Q16::from_raw(inv_.apply(x.raw(), 0)); }

 private:
  fixed::q16_detail::Mantissa inv_;
};

// sin x and cos x of one angle (the RNEA's link angles). double and Q31.32: the two functions
// above, bit for bit what separate calls give.
template <typename S>
inline void sincos(S x, S& s, S& c) {
  s = math::sin(x);
  c = math::cos(x);
}

// float (the M4F tick): one reduction by pi/2 for both, x = k pi/2 + r with |r| <= pi/4 (pi/2
// in three parts whose products with k are exact, Cody and Waite), then Cephes' sinf/cosf
// polynomials on r and the quadrant k mod 4. About a third of newlib's sinf + cosf in
// instructions; error against double sin/cos 7.8e-8 over |x| <= 8 rad (robot_rnea_test).
// |x| > 8192 (never a joint angle) and NaN take the library functions.
inline void sincos(float x, float& s, float& c) {
  if (!(x <= 8192.0f && x >= -8192.0f)) {
    s = std::sin(x);
    c = std::cos(x);
    return;
  }
  const float kf = x * 0.636619772367581343f;  // 2/pi
  const int k = static_cast<int>(kf >= 0.0f ? kf + 0.5f : kf - 0.5f);
  const float fk = static_cast<float>(k);
  const float r =
      ((x - fk * 1.5703125f) - fk * 4.837512969970703125e-4f) - fk * 7.54978995489188216e-8f;
  const float z = r * r;
  const float sr = ((-1.9515295891e-4f * z + 8.3321608736e-3f) * z - 1.6666654611e-1f) * z * r + r;
  const float cr =
      ((2.443315711809948e-5f * z - 1.388731625493765e-3f) * z + 4.166664568298827e-2f) * z * z -
      0.5f * z + 1.0f;
  const float a = (k & 1) != 0 ? cr : sr;  // sin of x up to the sign
  const float b = (k & 1) != 0 ? sr : cr;  // cos of x up to the sign
  s = (k & 2) != 0 ? -a : a;
  c = ((k + 1) & 2) != 0 ? -b : b;
}

}  // namespace ffdrive::math
