#pragma once
// Joint angles as Q3.28 integers (docs/trajectory.md, "Why Q3.28 integers"): 1 rad = 2^28
// LSB, range just under ±8 rad, which covers J6's ±2π (Table 1) with margin, and a resolution
// of 3.7e-9 rad. The difference queue takes its five-point sums on these integers, so the
// differences are exact and only the final scaling rounds.

#include <cstdint>
#include <type_traits>

#include "ffdrive/fixed/q16.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::traj {

using angle_q28 = std::int32_t;
using JointVecQ28 = Eigen::Matrix<angle_q28, static_cast<int>(kNumJoints), 1>;

inline constexpr int kQ28FracBits = 28;
inline constexpr std::int64_t kQ28One = std::int64_t{1} << kQ28FracBits;  // LSB per rad
// Largest magnitude accepted: the int32 limit, 2^31 - 1 LSB = 7.99999999627 rad.
inline constexpr double kQ28MaxRad = 2147483647.0 / 268435456.0;

enum class AngleStatus : std::uint8_t {
  kOk,
  kNotFinite,   // NaN or ±Inf: never becomes an angle
  kOutOfRange,  // |angle| above kQ28MaxRad
};

// rad -> Q3.28, rounded to nearest. Refuses NaN, ±Inf and |x| > kQ28MaxRad; `out` is left
// untouched on refusal.
template <typename S>
inline AngleStatus rad_to_q28(S angle_rad, angle_q28& out) {
  // NaN fails every comparison, and Inf - Inf is NaN: both fall into the refusal without
  // <cmath>, so a fixed-point S (always finite) passes straight through.
  const S zero_if_finite = angle_rad - angle_rad;
  if (!(zero_if_finite == zero_if_finite)) {
    return AngleStatus::kNotFinite;
  }
  const S max_rad = S(kQ28MaxRad);
  if (angle_rad > max_rad || angle_rad < -max_rad) {
    return AngleStatus::kOutOfRange;
  }
  const S scaled = angle_rad * S(static_cast<double>(kQ28One));
  // Round half away from zero; the magnitude check above keeps the result inside int32.
  const std::int64_t r = scaled >= S(0) ? static_cast<std::int64_t>(scaled + S(0.5))
                                        : -static_cast<std::int64_t>(-scaled + S(0.5));
  if (r > INT32_MAX || r < -INT32_MAX) {
    return AngleStatus::kOutOfRange;  // rounding at the very edge
  }
  out = static_cast<angle_q28>(r);
  return AngleStatus::kOk;
}

// Q3.28 (or any Q.28 sum held in int64, e.g. a five-point difference sum) -> rad as S.
// What the tick converts -- angles, their per-tick steps, position errors, difference sums --
// fits an int32 (|x| < 8 rad): that value converts in one int32 -> S conversion and one
// multiply by 2^-28 (a power of two: exact in float and double, 16 LSB in Q31.32, so exact there
// too; in float the result is rounded once instead of twice). Larger values, e.g. an estimate
// run beyond the joint limits, take the general path: the integer part and the fraction
// converted separately, so a fixed-point S never has to hold the raw LSB count.
template <typename S>
inline S q28_to_rad(std::int64_t value_q28) {
  if (value_q28 >= -std::int64_t{INT32_MAX} && value_q28 <= std::int64_t{INT32_MAX}) {
    constexpr S kRadPerLsb = S(1.0 / static_cast<double>(kQ28One));
    return S(static_cast<std::int32_t>(value_q28)) * kRadPerLsb;
  }
  const bool negative = value_q28 < 0;
  // Magnitude in unsigned arithmetic: well defined even for INT64_MIN.
  const std::uint64_t mag = negative ? std::uint64_t{0} - static_cast<std::uint64_t>(value_q28)
                                     : static_cast<std::uint64_t>(value_q28);
  const std::uint64_t whole = mag >> kQ28FracBits;
  const std::uint64_t frac = mag & static_cast<std::uint64_t>(kQ28One - 1);
  // whole < 2^36 for any int64: split it so each piece fits an int32 conversion.
  const S whole_s = S(static_cast<std::int32_t>(whole >> 16)) * S(65536) +
                    S(static_cast<std::int32_t>(whole & 0xFFFFu));
  const S frac_s = S(static_cast<std::int32_t>(frac)) * S(1.0 / static_cast<double>(kQ28One));
  const S r = whole_s + frac_s;
  return negative ? -r : r;
}

// Q15.16 (the M3 scalar): v / 2^12 rounded; beyond ±2^15 rad (never an angle the checks let
// through) ±max, counted. rad -> Q3.28 is exact: raw · 2^12.
template <>
inline fixed::Q16 q28_to_rad<fixed::Q16>(std::int64_t value_q28) {
  constexpr std::int64_t kLimit = (std::int64_t{1} << 43) - 2048;
  if (value_q28 >= kLimit || value_q28 <= -kLimit) {
    fixed::detail::count(fixed::saturation_counters().bound);
    return fixed::Q16::from_raw(value_q28 < 0 ? -fixed::Q16::kMaxRaw : fixed::Q16::kMaxRaw);
  }
  return fixed::Q16::from_raw(static_cast<std::int32_t>((value_q28 + 2048) >> 12));
}
template <>
inline AngleStatus rad_to_q28<fixed::Q16>(fixed::Q16 angle_rad, angle_q28& out) {
  constexpr std::int32_t kMaxRaw = (std::int32_t{8} << 16) - 1;  // 7.99998 rad
  if (angle_rad.raw() > kMaxRaw || angle_rad.raw() < -kMaxRaw)
    return AngleStatus::kOutOfRange;
  out = angle_rad.raw() * 4096;
  return AngleStatus::kOk;
}

// k · v · 2^-28 for a Q.28 integer v (a per-tick step, an error difference, a difference sum)
// and a set-up constant k (1/T, 1/(12 T), 1/(12 T²)): the rates of the tick. Floating point and
// Q31.32 hold k in S and compute q28_to_rad<S>(v) * k; Q15.16 could hold neither a one-count
// step (1e-3 LSB) nor 1/(12 T²), so it keeps k as a mantissa and takes v · k in 64 bits (inputs
// beyond ±2^31 LSB, or results beyond the format: ±max, counted).
template <typename S>
class Q28Rate {
 public:
  explicit Q28Rate(S k) : k_(k) {}
  S operator()(std::int64_t v) const { return q28_to_rad<S>(v) * k_; }

 private:
  S k_;
};
template <>
class Q28Rate<fixed::Q16> {
 public:
  explicit Q28Rate(double k) : k_(k) {}
  fixed::Q16 operator()(std::int64_t v) const {
    return fixed::Q16::from_raw(k_.apply(v, kQ28FracBits - fixed::Q16::kFracBits));
  }

 private:
  fixed::q16_detail::Mantissa k_;
};
// k from double: converted to S first where S holds it (the value the tick always used).
template <typename S>
inline Q28Rate<S> q28_rate(double k) {
  if constexpr (std::is_same_v<S, fixed::Q16>)
    return Q28Rate<S>(k);
  else
    return Q28Rate<S>(S(k));
}

// gain · v · 2^-28 (Kp times a Q3.28 position error): k * q28_to_rad<S>(v), and for Q15.16 the
// 64-bit product of the raw gain and the exact error, so the PD sees every encoder count.
template <typename S>
inline S q28_gain(S k, std::int64_t v) {
  return k * q28_to_rad<S>(v);
}
inline fixed::Q16 q28_gain(fixed::Q16 k, std::int64_t v) {
  // The gain's raw value is a mantissa of shift 16; an error beyond ±8 rad or a torque beyond
  // the format: ±max, counted (the following-error fault has latched long before).
  const fixed::q16_detail::Mantissa gain(k.raw(), fixed::Q16::kFracBits);
  return fixed::Q16::from_raw(gain.apply(v, kQ28FracBits - fixed::Q16::kFracBits));
}

// Whole-vector conversion; stops at the first joint refused and reports it in `bad_joint`.
template <typename S>
inline AngleStatus rad_to_q28(const JointVec<S>& q_rad, JointVecQ28& out,
                              std::size_t* bad_joint = nullptr) {
  JointVecQ28 tmp;
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const AngleStatus st =
        rad_to_q28(q_rad(static_cast<Eigen::Index>(i)), tmp(static_cast<Eigen::Index>(i)));
    if (st != AngleStatus::kOk) {
      if (bad_joint != nullptr) {
        *bad_joint = i;
      }
      return st;
    }
  }
  out = tmp;
  return AngleStatus::kOk;
}

template <typename S>
inline JointVec<S> q28_to_rad(const JointVecQ28& q) {
  JointVec<S> r;
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(kNumJoints); ++i) {
    r(i) = q28_to_rad<S>(q(i));
  }
  return r;
}

}  // namespace ffdrive::traj
