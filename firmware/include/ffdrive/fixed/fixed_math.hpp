#pragma once
// sin, cos, sqrt and abs of Q31.32 values, in integers only (no FPU, no tables), and their
// overloads in the core's scalar seam ffdrive::math (math.hpp includes this header).
//
// sin/cos: exact integer reduction modulo 2π to [-π, π], symmetries down to [0, π/4], then
// Taylor polynomials to x^11 (sin) and x^12 (cos) by Horner in Q31.32. Truncation < 1e-11 on
// [0, π/4]; the rounding of ~7 products and 7 coefficients adds a few LSB. Maximum error over
// |x| <= 8 rad, measured by tests/unit/fixed_arith_test.cpp on 2·10^6 points against double:
// 4.3e-10 (sin), 4.6e-10 (cos), i.e. 2 LSB; asserted <= 1e-9 (docs/fixed-point.md).
// sqrt: integer square root of the normalised raw value; relative error < 2^-31.

#include <cstdint>

#include "ffdrive/fixed/fixed.hpp"

namespace ffdrive::fixed {

namespace detail {

// floor(sqrt(v)) for a 64-bit v, bit by bit (32 iterations, no division).
inline std::uint64_t isqrt64(std::uint64_t v) {
  std::uint64_t res = 0;
  std::uint64_t bit = std::uint64_t{1} << 62;
  while (bit > v)
    bit >>= 2;
  while (bit != 0u) {
    if (v >= res + bit) {
      v -= res + bit;
      res = (res >> 1) + bit;
    } else {
      res >>= 1;
    }
    bit >>= 2;
  }
  return res;
}

inline constexpr Fixed kPi = Fixed(3.14159265358979323846);
inline constexpr Fixed kHalfPi = Fixed(1.57079632679489661923);
inline constexpr Fixed kQuarterPi = Fixed(0.78539816339744830962);
inline constexpr std::int64_t kTwoPiRaw = Fixed(6.28318530717958647692).raw();

// sin x and cos x for x in [0, π/4].
// Taylor coefficients, converted once at compile time (highest power first).
inline constexpr Fixed kSinCoef[6] = {Fixed(-1.0 / 39916800.0), Fixed(1.0 / 362880.0),
                                      Fixed(-1.0 / 5040.0),     Fixed(1.0 / 120.0),
                                      Fixed(-1.0 / 6.0),        Fixed(1)};
inline constexpr Fixed kCosCoef[7] = {Fixed(1.0 / 479001600.0),
                                      Fixed(-1.0 / 3628800.0),
                                      Fixed(1.0 / 40320.0),
                                      Fixed(-1.0 / 720.0),
                                      Fixed(1.0 / 24.0),
                                      Fixed(-1.0 / 2.0),
                                      Fixed(1)};

// sin x and cos x for x in [0, π/4], by Horner in x².
inline Fixed sin_poly(Fixed x) {
  const Fixed x2 = x * x;
  Fixed p = kSinCoef[0];
  for (int k = 1; k < 6; ++k)
    p = kSinCoef[k] + x2 * p;
  return x * p;
}
inline Fixed cos_poly(Fixed x) {
  const Fixed x2 = x * x;
  Fixed p = kCosCoef[0];
  for (int k = 1; k < 7; ++k)
    p = kCosCoef[k] + x2 * p;
  return p;
}

// x mod 2π into [-π, π], in integers (exact apart from the 2π constant's 0.5 LSB).
inline Fixed reduce(Fixed x) {
  std::int64_t r = x.raw() % kTwoPiRaw;  // |r| < 2π; % of int64 by a positive constant: defined
  if (r > kPi.raw())
    r -= kTwoPiRaw;
  else if (r < -kPi.raw())
    r += kTwoPiRaw;
  return Fixed::from_raw(r);
}

// sin and cos of r in [0, π/2].
inline Fixed sin_first_quadrant(Fixed r) {
  return r > kQuarterPi ? cos_poly(kHalfPi - r) : sin_poly(r);
}
inline Fixed cos_first_quadrant(Fixed r) {
  return r > kQuarterPi ? sin_poly(kHalfPi - r) : cos_poly(r);
}

}  // namespace detail

inline Fixed abs(Fixed x) {
  return x < Fixed() ? -x : x;
}

inline Fixed sin(Fixed x) {
  Fixed r = detail::reduce(x);
  const bool negative = r < Fixed();
  if (negative)
    r = -r;  // sin is odd
  if (r > detail::kHalfPi)
    r = detail::kPi - r;  // sin(π - r) = sin r
  const Fixed s = detail::sin_first_quadrant(r);
  return negative ? -s : s;
}

inline Fixed cos(Fixed x) {
  Fixed r = abs(detail::reduce(x));  // cos is even
  if (r > detail::kHalfPi)
    return -detail::cos_first_quadrant(detail::kPi - r);  // cos(π - r) = -cos r
  return detail::cos_first_quadrant(r);
}

// sqrt(x) = sqrt(raw · 2^32) in raw units: shift raw left by the largest even s <= 32 that
// keeps it in 64 bits, take the integer root, scale back by 2^((32 - s) / 2).
inline Fixed sqrt(Fixed x) {
  if (x < Fixed()) {
    detail::count(saturation_counters().sqrt_domain);
    return Fixed();
  }
  const auto v = static_cast<std::uint64_t>(x.raw());
  int s = 32;
  while (s > 0 && (v >> (64 - s)) != 0u)
    s -= 2;
  const std::uint64_t root = detail::isqrt64(v << s);
  return Fixed::from_raw(static_cast<std::int64_t>(root << ((32 - s) / 2)));
}

}  // namespace ffdrive::fixed

namespace ffdrive::math {

inline fixed::Fixed sin(fixed::Fixed x) {
  return fixed::sin(x);
}
inline fixed::Fixed cos(fixed::Fixed x) {
  return fixed::cos(x);
}
inline fixed::Fixed sqrt(fixed::Fixed x) {
  return fixed::sqrt(x);
}
inline fixed::Fixed abs(fixed::Fixed x) {
  return fixed::abs(x);
}
inline fixed::Fixed friction_sign(fixed::Fixed qd, fixed::Fixed eps_sq, fixed::Fixed) {
  return qd / fixed::sqrt(qd * qd + eps_sq);
}
inline fixed::Fixed friction_bump(fixed::Fixed c, fixed::Fixed qd, fixed::Fixed vs_sq,
                                  fixed::Fixed) {
  return c * vs_sq / (qd * qd + vs_sq);
}

}  // namespace ffdrive::math
