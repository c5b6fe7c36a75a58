#pragma once
// sin, cos, the friction's smooth sign and bump, sqrt and abs of Q15.16 values in 32-bit
// integers with 64-bit products (no FPU, no division in the tick), and their overloads in the
// core's scalar seam ffdrive::math (math.hpp includes this header).
//
// sincos: the angle in turns as a Q0.32 phase (one 32×32 multiply; the turn wraps for free),
//   the nearest quarter turn taken off, then polynomials in t = 4·(phase mod quarter) ∈ [-1, 1)
//   for sin(π t / 4) (to t^7) and cos(π t / 4) (to t^8) in Q30 by Horner; truncation < 3.2e-7,
//   far below the output's 2^-17 rounding. Measured error: tests/unit/q16_test.cpp.
// smooth_sign(x) = x / sqrt(1 + x²), bump(x) = 1 / (1 + x²): one reciprocal square root of
//   1 + x² (a 48-entry seed table and two Newton steps in Q31); |x| >= 256 gives ±1 and 0,
//   within 7.6e-6 and 1.6e-5 of the true values (one LSB).
// sqrt: integer square root (set-up code; the tick has none).

#include <cstdint>

#include "ffdrive/fixed/fixed_math.hpp"  // detail::isqrt64
#include "ffdrive/fixed/q16.hpp"

namespace ffdrive::fixed {

namespace q16_detail {

// 2^32 / (2π) turns per radian, scaled for a Q16 angle: phase = x_raw · kTurns >> 16.
inline constexpr std::int64_t kTurnsPerRadQ16 = 683565276;  // round(2^16 / (2π) · 2^16)

// Q30 coefficients of sin(π t / 4) (odd powers) and cos(π t / 4) (even powers), t ∈ [-1, 1).
inline constexpr std::int32_t kSin[4] = {843314857, -86699834, 2674041, -39273};
inline constexpr std::int32_t kCos[5] = {1073741824, -331168970, 17023473, -350031, 3856};

constexpr std::int32_t mul_q30(std::int32_t a, std::int32_t b) {
  return static_cast<std::int32_t>((static_cast<std::int64_t>(a) * b) >> 30);
}

// 1 / sqrt(m / 2^30) in Q15 at the middle of each sixteenth of m / 2^30 ∈ [1, 4).
inline constexpr std::uint16_t kRsqrtSeed[48] = {
    32268, 31332, 30474, 29682, 28949, 28268, 27632, 27038, 26481, 25956, 25462, 24994,
    24552, 24132, 23733, 23354, 22992, 22646, 22315, 21999, 21695, 21404, 21124, 20855,
    20596, 20346, 20106, 19873, 19649, 19431, 19221, 19018, 18821, 18630, 18444, 18264,
    18090, 17920, 17755, 17594, 17438, 17285, 17137, 16992, 16851, 16714, 16579, 16448};

// 1 / sqrt(u / 2^32) for u in [2^32, 2^49) as y · 2^-31 · 2^-half_exp.
struct Rsqrt {
  std::uint32_t y;  // Q31, in (0.5, 1]
  int half_exp;
};

inline int msb64(std::uint64_t u) {
  return 63 - __builtin_clzll(u);  // u != 0
}

inline Rsqrt rsqrt_q32(std::uint64_t u) {
  // u = m · 2^sh with m ∈ [2^30, 2^32) and sh even, so u / 2^32 = (m / 2^30) · 2^(sh - 2).
  const int b = msb64(u);                                // 32 .. 48
  const int sh = ((b - 31) & 1) == 0 ? b - 31 : b - 30;  // even, >= 2
  const auto m = static_cast<std::uint32_t>(u >> sh);
  std::uint32_t y = static_cast<std::uint32_t>(kRsqrtSeed[(m >> 26) - 16u]) << 16;  // Q31
  for (int k = 0; k < 2; ++k) {  // y <- y (3 - m y²) / 2: 1.6e-2 -> 3.8e-4 -> 2.2e-7
    const auto y2 = static_cast<std::uint32_t>((std::uint64_t{y} * y) >> 31);    // Q31
    const auto my2 = static_cast<std::uint32_t>((std::uint64_t{m} * y2) >> 31);  // Q30
    const std::uint32_t t = (3u << 30) - my2;                                    // Q30
    y = static_cast<std::uint32_t>((std::uint64_t{y} * t) >> 31);
  }
  return Rsqrt{y, (sh - 2) / 2};
}

constexpr std::uint32_t magnitude32(std::int32_t v) {
  return v < 0 ? 0u - static_cast<std::uint32_t>(v) : static_cast<std::uint32_t>(v);
}

inline constexpr std::uint32_t kSmoothLimitRaw = 256u << 16;  // |x| from which ±1 and 0

}  // namespace q16_detail

inline Q16 abs(Q16 x) {
  return x < Q16() ? -x : x;
}

inline void sincos(Q16 x, Q16& s, Q16& c) {
  using namespace q16_detail;
  const auto phase = static_cast<std::uint32_t>(
      static_cast<std::uint64_t>((static_cast<std::int64_t>(x.raw()) * kTurnsPerRadQ16) >> 16));
  const std::uint32_t k = (phase + (1u << 29)) >> 30;  // nearest quarter turn, mod 4
  const std::int32_t t = static_cast<std::int32_t>((phase - (k << 30)) << 2);  // Q31, [-1, 1)
  const auto z = static_cast<std::int32_t>((static_cast<std::int64_t>(t) * t) >> 32);  // Q30
  std::int32_t ps = kSin[3];
  for (int i = 2; i >= 0; --i)
    ps = kSin[i] + mul_q30(ps, z);
  const auto sn = static_cast<std::int32_t>((static_cast<std::int64_t>(ps) * t) >> 31);  // Q30
  std::int32_t cs = kCos[4];
  for (int i = 3; i >= 0; --i)
    cs = kCos[i] + mul_q30(cs, z);
  // Q30 -> Q16, rounded.
  const std::int32_t s16 = (sn + (1 << 13)) >> 14;
  const std::int32_t c16 = (cs + (1 << 13)) >> 14;
  switch (k & 3u) {
    case 0:
      s = Q16::from_raw(s16);
      c = Q16::from_raw(c16);
      break;
    case 1:
      s = Q16::from_raw(c16);
      c = Q16::from_raw(-s16);
      break;
    case 2:
      s = Q16::from_raw(-s16);
      c = Q16::from_raw(-c16);
      break;
    default:
      s = Q16::from_raw(-c16);
      c = Q16::from_raw(s16);
      break;
  }
}

inline Q16 sin(Q16 x) {
  Q16 s, c;
  sincos(x, s, c);
  return s;
}
inline Q16 cos(Q16 x) {
  Q16 s, c;
  sincos(x, s, c);
  return c;
}

// x / sqrt(1 + x²): the friction's smooth sign of x = q̇ / ε.
inline Q16 smooth_sign(Q16 x) {
  using namespace q16_detail;
  const std::uint32_t a = magnitude32(x.raw());
  std::uint32_t mag = Q16::kOneRaw;
  if (a < kSmoothLimitRaw) {
    const Rsqrt r = rsqrt_q32((std::uint64_t{1} << 32) + std::uint64_t{a} * a);
    const int sh = 31 + r.half_exp;
    mag =
        static_cast<std::uint32_t>((std::uint64_t{a} * r.y + (std::uint64_t{1} << (sh - 1))) >> sh);
  }
  const auto m = static_cast<std::int32_t>(mag);
  return Q16::from_raw(x.raw() < 0 ? -m : m);
}

// 1 / (1 + x²): the friction's breakaway bump of x = q̇ / v_s.
inline Q16 bump(Q16 x) {
  using namespace q16_detail;
  const std::uint32_t a = magnitude32(x.raw());
  if (a >= kSmoothLimitRaw)
    return Q16();
  const Rsqrt r = rsqrt_q32((std::uint64_t{1} << 32) + std::uint64_t{a} * a);
  const int sh = 46 + 2 * r.half_exp;
  return Q16::from_raw(
      static_cast<std::int32_t>((std::uint64_t{r.y} * r.y + (std::uint64_t{1} << (sh - 1))) >> sh));
}

// Set-up code only (the tick takes none).
inline Q16 sqrt(Q16 x) {
  if (x < Q16()) {
    detail::count(saturation_counters().sqrt_domain);
    return Q16();
  }
  const std::uint64_t v = static_cast<std::uint64_t>(x.raw()) << 16;
  return Q16::from_raw(static_cast<std::int32_t>(detail::isqrt64(v)));
}

}  // namespace ffdrive::fixed

namespace ffdrive::math {

inline fixed::Q16 sin(fixed::Q16 x) {
  return fixed::sin(x);
}
inline fixed::Q16 cos(fixed::Q16 x) {
  return fixed::cos(x);
}
inline void sincos(fixed::Q16 x, fixed::Q16& s, fixed::Q16& c) {
  fixed::sincos(x, s, c);
}
inline fixed::Q16 sqrt(fixed::Q16 x) {
  return fixed::sqrt(x);
}
inline fixed::Q16 abs(fixed::Q16 x) {
  return fixed::abs(x);
}
// The friction's forms of Q15.16 (math.hpp): from the inverse widths, the squares unused.
inline fixed::Q16 friction_sign(fixed::Q16 qd, fixed::Q16, fixed::Q16 inv_eps) {
  return fixed::smooth_sign(qd * inv_eps);
}
inline fixed::Q16 friction_bump(fixed::Q16 c, fixed::Q16 qd, fixed::Q16, fixed::Q16 inv_vs) {
  return c * fixed::bump(qd * inv_vs);
}

}  // namespace ffdrive::math
