#pragma once
// Q31.32 fixed point: the scalar of the M3 (no FPU) variant of the core templates.
//
// Why one 64-bit format for the templated engine: Controller<S>, RneaModel<S> and DiffWindow<S>
// use one scalar for every quantity, and those span about 1e-10 .. 1e5 in one expression
// (inertial parameters of 3e-5 × q̈ up to 700 rad/s² next to Kp 3e3 N·m/rad × e; q̈ numerators
// of 4e-4 rad scaled by 1/(12 T²) = 8.3e4). No 32-bit Q format holds both ends (docs/fixed-point.md
// has the per-quantity table), so the engine runs on int64 with 32 fraction bits: range ±2^31,
// resolution 2^-32 = 2.3e-10. The representation edges keep their own narrower formats
// (Q3.28 int32 angles, int32 encoder counts, see traj/angle_q28.hpp, control/encoder.hpp).
//
// Arithmetic is explicit and saturating: every operation that would leave the range returns
// ±kMaxRaw and increments a counter in saturation_counters(); no operation has undefined
// behaviour for any pair of raw values, INT64_MIN included. Products and quotients round to
// nearest (ties away from zero), symmetric in sign. Only 32×32→64 integer multiplies are used
// (UMULL on Cortex-M3), and the result is bit-identical on every C++ implementation.
//
// C++17-clean: math.hpp includes this header, and math.hpp is included by the Simbody units.

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <type_traits>

namespace ffdrive::fixed {

// Saturation events since the last reset. The only mutable global of the core: written only
// when an operation saturates, read and reset by whoever owns the fixed-point tick (the ISR on
// the M3 image, one test at a time on the host).
struct SaturationCounters {
  std::uint32_t add_sub = 0;      // a sum or difference left the range
  std::uint32_t mul = 0;          // a product left the range
  std::uint32_t div = 0;          // a quotient left the range
  std::uint32_t div_by_zero = 0;  // x / 0: ±max (0 / 0 = 0)
  std::uint32_t convert = 0;      // a double/float/integer outside the range, or NaN (-> 0)
  std::uint32_t sqrt_domain = 0;  // sqrt of a negative number (-> 0)
  std::uint32_t bound = 0;        // a stage input outside its proven range (Q15.16), limited
  std::uint32_t total() const {
    return add_sub + mul + div + div_by_zero + convert + sqrt_domain + bound;
  }
};

inline SaturationCounters& saturation_counters() {
  static SaturationCounters counters;  // zero-initialised: no guard, no constructor
  return counters;
}
inline void reset_saturation_counters() {
  saturation_counters() = SaturationCounters{};
}

namespace detail {
// Unsigned wrap-around counter increment (never UB).
inline void count(std::uint32_t& c) {
  c = c + 1u;
}
// |v| as unsigned, defined for INT64_MIN too.
constexpr std::uint64_t magnitude(std::int64_t v) {
  return v < 0 ? std::uint64_t{0} - static_cast<std::uint64_t>(v) : static_cast<std::uint64_t>(v);
}
}  // namespace detail

class Fixed {
 public:
  static constexpr int kFracBits = 32;
  static constexpr std::int64_t kOneRaw = std::int64_t{1} << kFracBits;
  // Symmetric range: -kMaxRaw .. kMaxRaw, so negation never overflows.
  static constexpr std::int64_t kMaxRaw = std::numeric_limits<std::int64_t>::max();
  static constexpr double kMax = 2147483648.0;  // 2^31, exclusive bound of the value

  constexpr Fixed() = default;

  // From floating point, rounded to nearest; saturates (counted) outside ±2^31, NaN -> 0.
  template <typename F, std::enable_if_t<std::is_floating_point_v<F>, int> = 0>
  constexpr explicit Fixed(F value) : raw_(from_double(static_cast<double>(value))) {}

  // From an integer, exact; saturates (counted) outside ±2^31.
  template <typename I, std::enable_if_t<std::is_integral_v<I>, int> = 0>
  constexpr explicit Fixed(I value) : raw_(from_integer(value)) {}

  static constexpr Fixed from_raw(std::int64_t raw) {
    Fixed f;
    f.raw_ = raw;
    return f;
  }
  constexpr std::int64_t raw() const { return raw_; }

  constexpr double to_double() const { return static_cast<double>(raw_) * (1.0 / 4294967296.0); }
  constexpr explicit operator double() const { return to_double(); }
  constexpr explicit operator float() const { return static_cast<float>(to_double()); }
  // Toward zero, like a float -> integer conversion.
  constexpr explicit operator std::int64_t() const {
    const std::uint64_t whole = detail::magnitude(raw_) >> kFracBits;
    return raw_ < 0 ? -static_cast<std::int64_t>(whole) : static_cast<std::int64_t>(whole);
  }
  constexpr explicit operator std::int32_t() const {
    // |value| < 2^31 always, but +2^31 - 2^-32 truncates to 2^31 - 1: fits.
    return static_cast<std::int32_t>(static_cast<std::int64_t>(*this));
  }

  // ---- arithmetic ----
  friend Fixed operator+(Fixed a, Fixed b) { return from_raw(add_raw(a.raw_, b.raw_)); }
  friend Fixed operator-(Fixed a, Fixed b) { return from_raw(sub_raw(a.raw_, b.raw_)); }
  friend Fixed operator-(Fixed a) { return from_raw(negate_raw(a.raw_)); }
  friend Fixed operator+(Fixed a) { return a; }
  friend Fixed operator*(Fixed a, Fixed b) { return from_raw(mul_raw(a.raw_, b.raw_)); }
  friend Fixed operator/(Fixed a, Fixed b) { return from_raw(div_raw(a.raw_, b.raw_)); }
  Fixed& operator+=(Fixed b) { return *this = *this + b; }
  Fixed& operator-=(Fixed b) { return *this = *this - b; }
  Fixed& operator*=(Fixed b) { return *this = *this * b; }
  Fixed& operator/=(Fixed b) { return *this = *this / b; }

  friend constexpr bool operator==(Fixed a, Fixed b) { return a.raw_ == b.raw_; }
  friend constexpr bool operator!=(Fixed a, Fixed b) { return a.raw_ != b.raw_; }
  friend constexpr bool operator<(Fixed a, Fixed b) { return a.raw_ < b.raw_; }
  friend constexpr bool operator<=(Fixed a, Fixed b) { return a.raw_ <= b.raw_; }
  friend constexpr bool operator>(Fixed a, Fixed b) { return a.raw_ > b.raw_; }
  friend constexpr bool operator>=(Fixed a, Fixed b) { return a.raw_ >= b.raw_; }

  // ---- raw operations (public for tests and the math functions) ----

  static std::int64_t saturate(bool negative, std::uint32_t& counter) {
    detail::count(counter);
    return negative ? -kMaxRaw : kMaxRaw;
  }

  static std::int64_t negate_raw(std::int64_t a) {
    // -INT64_MIN does not exist: it saturates to +max (INT64_MIN only comes from from_raw).
    if (a == std::numeric_limits<std::int64_t>::min())
      return saturate(false, saturation_counters().add_sub);
    return -a;
  }

  static std::int64_t add_raw(std::int64_t a, std::int64_t b) {
    // Sum in unsigned arithmetic (wraps, defined), overflow iff both signs agree and differ
    // from the result's.
    const std::uint64_t s = static_cast<std::uint64_t>(a) + static_cast<std::uint64_t>(b);
    const auto r = static_cast<std::int64_t>(s);  // modular conversion (C++20; GCC in C++17)
    if ((a < 0) == (b < 0) && (r < 0) != (a < 0))
      return saturate(a < 0, saturation_counters().add_sub);
    if (r == std::numeric_limits<std::int64_t>::min())  // keep the range symmetric
      return saturate(true, saturation_counters().add_sub);
    return r;
  }

  static std::int64_t sub_raw(std::int64_t a, std::int64_t b) {
    // Overflow iff the signs differ and the result's sign differs from a's.
    const std::uint64_t s = static_cast<std::uint64_t>(a) - static_cast<std::uint64_t>(b);
    const auto r = static_cast<std::int64_t>(s);
    if ((a < 0) != (b < 0) && (r < 0) != (a < 0))
      return saturate(a < 0, saturation_counters().add_sub);
    if (r == std::numeric_limits<std::int64_t>::min())
      return saturate(true, saturation_counters().add_sub);
    return r;
  }

  static std::int64_t mul_raw(std::int64_t a, std::int64_t b) {
    const bool negative = (a < 0) != (b < 0);
    const std::uint64_t ua = detail::magnitude(a), ub = detail::magnitude(b);
    const auto ah = static_cast<std::uint32_t>(ua >> 32), al = static_cast<std::uint32_t>(ua);
    const auto bh = static_cast<std::uint32_t>(ub >> 32), bl = static_cast<std::uint32_t>(ub);
    // |a·b| / 2^32 = hh·2^32 + hl + lh + ll / 2^32, each partial product 32×32 -> 64 bits.
    const std::uint64_t hh = std::uint64_t{ah} * bh;
    if ((hh >> 31) != 0u)
      return saturate(negative, saturation_counters().mul);
    const std::uint64_t hl = std::uint64_t{ah} * bl;
    const std::uint64_t lh = std::uint64_t{al} * bh;
    const std::uint64_t ll = std::uint64_t{al} * bl;
    std::uint64_t r = hh << 32;
    const std::uint64_t terms[3] = {hl, lh, (ll >> 32) + ((ll >> 31) & 1u)};  // round half up
    for (const std::uint64_t t : terms) {
      const std::uint64_t s = r + t;
      if (s < t)
        return saturate(negative, saturation_counters().mul);
      r = s;
    }
    if (r > static_cast<std::uint64_t>(kMaxRaw))
      return saturate(negative, saturation_counters().mul);
    const auto m = static_cast<std::int64_t>(r);
    return negative ? -m : m;
  }

  static std::int64_t div_raw(std::int64_t a, std::int64_t b) {
    if (b == 0) {
      if (a == 0) {
        detail::count(saturation_counters().div_by_zero);
        return 0;
      }
      return saturate(a < 0, saturation_counters().div_by_zero);
    }
    const bool negative = (a < 0) != (b < 0);
    const std::uint64_t ua = detail::magnitude(a), ub = detail::magnitude(b);
    // The quotient ua·2^32 / ub reaches 2^63 exactly when ua >= 2^31·ub.
    if ((ua >> 31) >= ub)
      return saturate(negative, saturation_counters().div);
    std::uint64_t q = 0, rem = 0;
    if ((ua >> 32) == 0u) {
      const std::uint64_t n = ua << 32;  // fits: one 64-bit division
      q = n / ub;
      rem = n % ub;
    } else {
      // Restoring division of the 96-bit ua·2^32: bits 95..64 (= ua >> 32) are below ub,
      // so the quotient's 64 bits come from the remaining 64 numerator bits.
      rem = ua >> 32;
      for (int i = 63; i >= 0; --i) {
        const std::uint64_t bit = i >= 32 ? (ua >> (i - 32)) & 1u : 0u;
        const bool carry = (rem >> 63) != 0u;  // rem·2 would need a 65th bit
        rem = (rem << 1) | bit;
        q <<= 1;
        if (carry || rem >= ub) {
          rem -= ub;
          q |= 1u;
        }
      }
    }
    if (rem >= ub - rem)
      ++q;  // round half up on the magnitude
    if (q > static_cast<std::uint64_t>(kMaxRaw))
      return saturate(negative, saturation_counters().div);
    const auto m = static_cast<std::int64_t>(q);
    return negative ? -m : m;
  }

 private:
  static constexpr std::int64_t from_double(double v) {
    if (!(v == v)) {  // NaN
      detail::count(saturation_counters().convert);
      return 0;
    }
    if (v >= kMax || v <= -kMax) {
      detail::count(saturation_counters().convert);
      return v > 0.0 ? kMaxRaw : -kMaxRaw;
    }
    const double scaled = v * 4294967296.0;  // exact: a power of two
    const double rounded = scaled >= 0.0 ? scaled + 0.5 : scaled - 0.5;
    // |rounded| <= 2^63 - 2^10 + 0.5 < 2^63 after the check above: the conversion is defined.
    if (rounded >= 9223372036854775807.0 || rounded <= -9223372036854775807.0)
      return rounded > 0.0 ? kMaxRaw : -kMaxRaw;
    return static_cast<std::int64_t>(rounded);
  }

  template <typename I>
  static constexpr std::int64_t from_integer(I value) {
    if constexpr (std::is_signed_v<I>) {
      const auto v = static_cast<std::int64_t>(value);
      if (v >= (std::int64_t{1} << 31) || v <= -(std::int64_t{1} << 31)) {
        detail::count(saturation_counters().convert);
        return v > 0 ? kMaxRaw : -kMaxRaw;
      }
      return v * kOneRaw;
    } else {
      const auto v = static_cast<std::uint64_t>(value);
      if (v >= (std::uint64_t{1} << 31)) {
        detail::count(saturation_counters().convert);
        return kMaxRaw;
      }
      return static_cast<std::int64_t>(v) * kOneRaw;
    }
  }

  std::int64_t raw_ = 0;
};

inline constexpr Fixed kFixedMax = Fixed::from_raw(Fixed::kMaxRaw);
inline constexpr Fixed kFixedMin = Fixed::from_raw(-Fixed::kMaxRaw);

}  // namespace ffdrive::fixed

namespace Eigen {

// Lets Eigen::Matrix<Fixed, R, C> work: a real, signed, non-integer scalar with a constructor.
template <>
struct NumTraits<ffdrive::fixed::Fixed> : GenericNumTraits<ffdrive::fixed::Fixed> {
  using Fixed = ffdrive::fixed::Fixed;
  using Real = Fixed;
  using NonInteger = Fixed;
  using Literal = Fixed;
  using Nested = Fixed;
  enum {
    IsComplex = 0,
    IsInteger = 0,
    IsSigned = 1,
    RequireInitialization = 1,
    ReadCost = 1,
    AddCost = 4,
    MulCost = 16,
  };
  static inline Fixed epsilon() { return Fixed::from_raw(1); }
  static inline Fixed dummy_precision() { return Fixed::from_raw(std::int64_t{1} << 12); }
  static inline Fixed highest() { return ffdrive::fixed::kFixedMax; }
  static inline Fixed lowest() { return ffdrive::fixed::kFixedMin; }
  static inline int digits10() { return 9; }
  static inline int digits() { return 63; }
};

}  // namespace Eigen
