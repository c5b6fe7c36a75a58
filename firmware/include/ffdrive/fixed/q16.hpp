#pragma once
// Q15.16 fixed point in an int32: the 32-bit scalar for a Cortex-M3 (no FPU) tick.
//
// Storage 32 bits, products 64 bits: a multiply is SMULL, the rounding add and one 64-bit shift
// (five instructions on the M3), an add is one ADD. Range ±2^15, resolution 2^-16 = 1.5e-5.
//
// Where the range is checked. `+ - *` do NOT saturate: they wrap (defined, unsigned arithmetic)
// and cost one or five instructions. Staying in range is the caller's proof, made once per
// stage: the feedforward takes its inputs through `bounded()` (saturated and counted at the
// stage boundary), and inside the stage every quantity is bounded by the envelope analysis of
// docs/fixed-point.md. What enters from outside -- construction from floating point or integers,
// division (set-up only, never in the tick) -- saturates and counts in
// fixed::saturation_counters(), like Q31.32.
//
// One 32-bit format cannot hold the RNEA's quantities in SI units (3e-5 kg·m² inertias next to
// 1 170 N·m torques); the RNEA therefore runs this type in normalised units (robot::ModelUnits,
// length 1/8 m, time 1/8 s, mass 1 kg: every quantity between ~1e-3 and ~1e3, torque unit
// 1 N·m). See docs/fixed-point.md, "The 32-bit candidate".

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <type_traits>

#include "ffdrive/fixed/fixed.hpp"  // saturation_counters()

namespace ffdrive::fixed {

class Q16 {
 public:
  static constexpr int kFracBits = 16;
  static constexpr std::int32_t kOneRaw = std::int32_t{1} << kFracBits;
  // Symmetric range for conversions and bounds: -kMaxRaw .. kMaxRaw.
  static constexpr std::int32_t kMaxRaw = std::numeric_limits<std::int32_t>::max();
  static constexpr double kMax = 32768.0;  // 2^15, exclusive bound of the value

  constexpr Q16() = default;

  // From floating point, rounded to nearest; saturates (counted) outside ±2^15, NaN -> 0.
  template <typename F, std::enable_if_t<std::is_floating_point_v<F>, int> = 0>
  constexpr explicit Q16(F value) : raw_(from_double(static_cast<double>(value))) {}

  // From an integer, exact; saturates (counted) outside ±2^15.
  template <typename I, std::enable_if_t<std::is_integral_v<I>, int> = 0>
  constexpr explicit Q16(I value) : raw_(from_integer(value)) {}

  static constexpr Q16 from_raw(std::int32_t raw) {
    Q16 f;
    f.raw_ = raw;
    return f;
  }
  constexpr std::int32_t raw() const { return raw_; }

  constexpr double to_double() const { return static_cast<double>(raw_) * (1.0 / 65536.0); }
  constexpr explicit operator double() const { return to_double(); }
  constexpr explicit operator float() const { return static_cast<float>(raw_) * (1.0f / 65536.0f); }
  // Toward zero, like a float -> integer conversion.
  constexpr explicit operator std::int32_t() const {
    return raw_ < 0 ? -static_cast<std::int32_t>((-static_cast<std::int64_t>(raw_)) >> kFracBits)
                    : raw_ >> kFracBits;
  }
  constexpr explicit operator std::int64_t() const {
    return static_cast<std::int64_t>(static_cast<std::int32_t>(*this));
  }

  // ---- arithmetic: wrapping, no saturation (see the header comment) ----
  friend constexpr Q16 operator+(Q16 a, Q16 b) { return from_raw(wrap(u(a.raw_) + u(b.raw_))); }
  friend constexpr Q16 operator-(Q16 a, Q16 b) { return from_raw(wrap(u(a.raw_) - u(b.raw_))); }
  friend constexpr Q16 operator-(Q16 a) { return from_raw(wrap(0u - u(a.raw_))); }
  friend constexpr Q16 operator+(Q16 a) { return a; }
  friend constexpr Q16 operator*(Q16 a, Q16 b) { return from_raw(mul_raw(a.raw_, b.raw_)); }
  // Saturating and counted; a 64-bit division: set-up code only, never the tick.
  friend Q16 operator/(Q16 a, Q16 b) { return from_raw(div_raw(a.raw_, b.raw_)); }
  Q16& operator+=(Q16 b) { return *this = *this + b; }
  Q16& operator-=(Q16 b) { return *this = *this - b; }
  Q16& operator*=(Q16 b) { return *this = *this * b; }
  Q16& operator/=(Q16 b) { return *this = *this / b; }

  friend constexpr bool operator==(Q16 a, Q16 b) { return a.raw_ == b.raw_; }
  friend constexpr bool operator!=(Q16 a, Q16 b) { return a.raw_ != b.raw_; }
  friend constexpr bool operator<(Q16 a, Q16 b) { return a.raw_ < b.raw_; }
  friend constexpr bool operator<=(Q16 a, Q16 b) { return a.raw_ <= b.raw_; }
  friend constexpr bool operator>(Q16 a, Q16 b) { return a.raw_ > b.raw_; }
  friend constexpr bool operator>=(Q16 a, Q16 b) { return a.raw_ >= b.raw_; }

  // a·b / 2^16 rounded half up, wrapped to 32 bits (the 64-bit product itself never overflows).
  static constexpr std::int32_t mul_raw(std::int32_t a, std::int32_t b) {
    const std::int64_t p = static_cast<std::int64_t>(a) * b + (std::int64_t{1} << (kFracBits - 1));
    return wrap64(p >> kFracBits);  // arithmetic shift (GCC; defined from C++20)
  }

  // a·2^16 / b rounded to nearest (ties away from zero); outside the range or b = 0: ±max,
  // counted (0 / 0 = 0, counted).
  static std::int32_t div_raw(std::int32_t a, std::int32_t b) {
    if (b == 0) {
      detail::count(saturation_counters().div_by_zero);
      return a == 0 ? 0 : (a < 0 ? -kMaxRaw : kMaxRaw);
    }
    const bool negative = (a < 0) != (b < 0);
    const std::uint64_t ua = detail::magnitude(a), ub = detail::magnitude(b);
    const std::uint64_t n = ua << kFracBits;  // < 2^48: fits
    std::uint64_t q = n / ub;
    if (n % ub >= ub - n % ub)
      ++q;
    if (q > static_cast<std::uint64_t>(kMaxRaw)) {
      detail::count(saturation_counters().div);
      return negative ? -kMaxRaw : kMaxRaw;
    }
    const auto m = static_cast<std::int32_t>(q);
    return negative ? -m : m;
  }

 private:
  static constexpr std::uint32_t u(std::int32_t v) { return static_cast<std::uint32_t>(v); }
  // Modular conversion (defined in C++20, GCC's documented behaviour in C++17).
  static constexpr std::int32_t wrap(std::uint32_t v) { return static_cast<std::int32_t>(v); }
  static constexpr std::int32_t wrap64(std::int64_t v) {
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(static_cast<std::uint64_t>(v)));
  }

  static constexpr std::int32_t from_double(double v) {
    if (!(v == v)) {  // NaN
      detail::count(saturation_counters().convert);
      return 0;
    }
    if (v >= kMax || v <= -kMax) {
      detail::count(saturation_counters().convert);
      return v > 0.0 ? kMaxRaw : -kMaxRaw;
    }
    const double scaled = v * 65536.0;  // exact: a power of two
    const double rounded = scaled >= 0.0 ? scaled + 0.5 : scaled - 0.5;
    if (rounded >= 2147483647.0 || rounded <= -2147483647.0)
      return rounded > 0.0 ? kMaxRaw : -kMaxRaw;
    return static_cast<std::int32_t>(rounded);
  }

  template <typename I>
  static constexpr std::int32_t from_integer(I value) {
    if constexpr (std::is_signed_v<I>) {
      const auto v = static_cast<std::int64_t>(value);
      if (v >= (std::int64_t{1} << 15) || v <= -(std::int64_t{1} << 15)) {
        detail::count(saturation_counters().convert);
        return v > 0 ? kMaxRaw : -kMaxRaw;
      }
      return static_cast<std::int32_t>(v * kOneRaw);
    } else {
      const auto v = static_cast<std::uint64_t>(value);
      if (v >= (std::uint64_t{1} << 15)) {
        detail::count(saturation_counters().convert);
        return kMaxRaw;
      }
      return static_cast<std::int32_t>(v) * kOneRaw;
    }
  }

  std::int32_t raw_ = 0;
};

namespace q16_detail {

// A set-up constant c as m · 2^-shift with |m| < 2^31 and the largest such shift: c to 31
// significant bits however small or large, for constants Q15.16 cannot hold itself (T/2 is 33
// LSB, 0.7 % off; 1/(12 T²) = 83 333 is out of range).
struct Mantissa {
  std::int32_t m = 0;
  int shift = 0;
  Mantissa() = default;
  constexpr Mantissa(std::int32_t mantissa, int shift_bits) : m(mantissa), shift(shift_bits) {}
  explicit Mantissa(double c) {
    double a = c < 0.0 ? -c : c;
    if (!(a > 0.0) || a > 1e15)  // zero, NaN, absurd: zero, counted unless exactly zero
    {
      if (!(c == 0.0))
        detail::count(saturation_counters().convert);
      return;
    }
    shift = 0;
    while (a * 2.0 < 2147483647.0 && shift < 62) {
      a *= 2.0;
      ++shift;
    }
    while (a >= 2147483647.0) {
      a *= 0.5;
      --shift;
    }
    const auto r = static_cast<std::int32_t>(a + 0.5);
    m = c < 0.0 ? -r : r;
  }
  // v · c · 2^-extra rounded half up, as a Q15.16 raw value; outside the range: ±max, counted
  // in `bound` (the caller's input was beyond what its stage covers).
  std::int32_t apply(std::int64_t v, int extra) const {
    const int sh = shift + extra;
    if (v > INT32_MAX || v < -INT32_MAX || sh <= 0 || sh > 62) {
      if (v == 0 || m == 0)
        return 0;
      detail::count(saturation_counters().bound);
      return (v < 0) != (m < 0) ? -std::numeric_limits<std::int32_t>::max()
                                : std::numeric_limits<std::int32_t>::max();
    }
    const std::int64_t p = v * m + (std::int64_t{1} << (sh - 1));  // |v|, |m| < 2^31
    const std::int64_t r = p >> sh;
    if (r > INT32_MAX || r < -INT32_MAX) {
      detail::count(saturation_counters().bound);
      return r < 0 ? -std::numeric_limits<std::int32_t>::max()
                   : std::numeric_limits<std::int32_t>::max();
    }
    return static_cast<std::int32_t>(r);
  }
};

}  // namespace q16_detail

// x limited to ±limit (limit >= 0); a value outside is a range event at a stage boundary:
// limited and counted in saturation_counters().bound. Never silent.
inline Q16 bounded(Q16 x, Q16 limit) {
  if (x > limit) {
    detail::count(saturation_counters().bound);
    return limit;
  }
  if (x < -limit) {
    detail::count(saturation_counters().bound);
    return -limit;
  }
  return x;
}

}  // namespace ffdrive::fixed

namespace Eigen {

template <>
struct NumTraits<ffdrive::fixed::Q16> : GenericNumTraits<ffdrive::fixed::Q16> {
  using Q16 = ffdrive::fixed::Q16;
  using Real = Q16;
  using NonInteger = Q16;
  using Literal = Q16;
  using Nested = Q16;
  enum {
    IsComplex = 0,
    IsInteger = 0,
    IsSigned = 1,
    RequireInitialization = 1,
    ReadCost = 1,
    AddCost = 1,
    MulCost = 5,
  };
  static inline Q16 epsilon() { return Q16::from_raw(1); }
  static inline Q16 dummy_precision() { return Q16::from_raw(16); }
  static inline Q16 highest() { return Q16::from_raw(Q16::kMaxRaw); }
  static inline Q16 lowest() { return Q16::from_raw(-Q16::kMaxRaw); }
  static inline int digits10() { return 4; }
  static inline int digits() { return 31; }
};

}  // namespace Eigen
