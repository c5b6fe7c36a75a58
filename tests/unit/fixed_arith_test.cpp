// Q31.32 arithmetic against an exact 128-bit reference: every operation equals the exactly
// rounded result or saturates to ±max and counts; never UB (this test also runs under UBSan in
// the host-asan tree), at INT64_MIN / -1 / 0 / 1 / INT64_MAX and on random raw values.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <random>
#include <vector>

#include "ffdrive/fixed/fixed_math.hpp"

using ffdrive::fixed::Fixed;
using ffdrive::fixed::saturation_counters;

namespace {

using i128 = __int128;
constexpr std::int64_t kMax = Fixed::kMaxRaw;
constexpr std::int64_t kMin64 = std::numeric_limits<std::int64_t>::min();

// Rounds a/b to nearest, ties away from zero (b > 0).
i128 div_round(i128 a, i128 b) {
  const bool neg = a < 0;
  const i128 m = neg ? -a : a;
  const i128 q = (2 * m + b) / (2 * b);  // floor(m/b + 1/2): half away from zero
  return neg ? -q : q;
}

// Expected raw result and whether it saturates.
struct Expect {
  std::int64_t raw;
  bool saturated;
};
Expect clamp(i128 v) {
  if (v > kMax)
    return {kMax, true};
  if (v < -kMax)
    return {-kMax, true};
  return {static_cast<std::int64_t>(v), false};
}
i128 value(std::int64_t raw) {
  return raw;
}

Expect ref_add(std::int64_t a, std::int64_t b) {
  return clamp(value(a) + value(b));
}
Expect ref_sub(std::int64_t a, std::int64_t b) {
  return clamp(value(a) - value(b));
}
Expect ref_mul(std::int64_t a, std::int64_t b) {
  // |a·b| < 2^126: fits i128; divide by 2^32 with symmetric rounding.
  const i128 p = value(a) * value(b);
  const i128 m = ((p < 0 ? -p : p) + (i128{1} << 31)) >> 32;  // half away from zero
  return clamp(p < 0 ? -m : m);
}
Expect ref_div(std::int64_t a, std::int64_t b) {
  if (b == 0)
    return a == 0 ? Expect{0, false} : Expect{a < 0 ? -kMax : kMax, true};
  const i128 n = value(a) * (i128{1} << 32);
  const bool neg = (n < 0) != (b < 0);
  const i128 q = div_round(n < 0 ? -n : n, b < 0 ? -value(b) : value(b));
  return clamp(neg ? -q : q);
}

// Checks one operation: result and counter behaviour.
template <typename Op>
void check(const char* name, std::int64_t a, std::int64_t b, Op op, Expect e) {
  ffdrive::fixed::reset_saturation_counters();
  const Fixed r = op(Fixed::from_raw(a), Fixed::from_raw(b));
  ASSERT_EQ(r.raw(), e.raw) << name << "(" << a << ", " << b << ")";
  ASSERT_EQ(saturation_counters().total() != 0u, e.saturated)
      << name << "(" << a << ", " << b << ")";
}

void check_all(std::int64_t a, std::int64_t b) {
  // INT64_MIN is outside the symmetric range: as an operand it behaves as -2^63 exactly.
  check(
      "add", a, b, [](Fixed x, Fixed y) { return x + y; }, ref_add(a, b));
  check(
      "sub", a, b, [](Fixed x, Fixed y) { return x - y; }, ref_sub(a, b));
  check(
      "mul", a, b, [](Fixed x, Fixed y) { return x * y; }, ref_mul(a, b));
  if (b != 0 || a != 0) {
    check(
        "div", a, b, [](Fixed x, Fixed y) { return x / y; }, ref_div(a, b));
  }
}

}  // namespace

TEST(FixedArith, EdgeValuesExactOrSaturatedAndCounted) {
  const std::vector<std::int64_t> edges = {kMin64,
                                           -kMax,
                                           -kMax + 1,
                                           -Fixed::kOneRaw,
                                           -1,
                                           0,
                                           1,
                                           Fixed::kOneRaw,
                                           kMax - 1,
                                           kMax,
                                           std::int64_t{1} << 31,
                                           -(std::int64_t{1} << 31),
                                           0x7fffffffLL,
                                           3,
                                           -3,
                                           Fixed::kOneRaw * 46341};
  for (const auto a : edges)
    for (const auto b : edges)
      check_all(a, b);
}

TEST(FixedArith, RandomRawValuesMatch128BitReference) {
  std::mt19937_64 rng(8);
  std::uniform_int_distribution<int> bits(0, 63);
  // Magnitudes spread over every bit length so products and quotients hit every regime.
  auto draw = [&] {
    const int n = bits(rng);
    const std::int64_t mag = static_cast<std::int64_t>(rng() >> (63 - n)) & kMax;
    return (rng() & 1u) != 0u ? -mag : mag;
  };
  for (int i = 0; i < 300000; ++i)
    check_all(draw(), draw());
}

TEST(FixedArith, NegationAndAbsAtTheEdges) {
  ffdrive::fixed::reset_saturation_counters();
  EXPECT_EQ((-Fixed::from_raw(kMax)).raw(), -kMax);
  EXPECT_EQ((-Fixed::from_raw(-kMax)).raw(), kMax);
  EXPECT_EQ(saturation_counters().total(), 0u);
  EXPECT_EQ((-Fixed::from_raw(kMin64)).raw(), kMax);  // saturates, counted
  EXPECT_EQ(saturation_counters().add_sub, 1u);
  EXPECT_EQ(ffdrive::math::abs(Fixed::from_raw(kMin64)).raw(), kMax);
  EXPECT_EQ(ffdrive::math::abs(Fixed(-2.5)).raw(), Fixed(2.5).raw());
}

TEST(FixedArith, ConversionsRoundSaturateAndCount) {
  ffdrive::fixed::reset_saturation_counters();
  EXPECT_EQ(Fixed(1.5).raw(), 3 * (Fixed::kOneRaw / 2));
  EXPECT_EQ(Fixed(-1.5).raw(), -3 * (Fixed::kOneRaw / 2));
  EXPECT_EQ(Fixed(0x7fffffff).raw(), std::int64_t{0x7fffffff} * Fixed::kOneRaw);  // INT32_MAX
  EXPECT_EQ(Fixed(-0x7fffffff).raw(), -std::int64_t{0x7fffffff} * Fixed::kOneRaw);
  EXPECT_EQ(Fixed(1.0 / 4294967296.0).raw(), 1);
  EXPECT_EQ(Fixed(0.4 / 4294967296.0).raw(), 0);
  EXPECT_EQ(Fixed(-0.6 / 4294967296.0).raw(), -1);
  EXPECT_EQ(static_cast<std::int64_t>(Fixed(-2.75)), -2);  // toward zero
  EXPECT_EQ(static_cast<std::int64_t>(Fixed(2.75)), 2);
  EXPECT_DOUBLE_EQ(static_cast<double>(Fixed(-123.25)), -123.25);
  EXPECT_EQ(saturation_counters().total(), 0u);

  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_EQ(Fixed(nan).raw(), 0);
  EXPECT_EQ(Fixed(inf).raw(), kMax);
  EXPECT_EQ(Fixed(-inf).raw(), -kMax);
  EXPECT_EQ(Fixed(2147483648.0).raw(), kMax);
  EXPECT_EQ(Fixed(-2147483648.0).raw(), -kMax);
  EXPECT_EQ(Fixed(std::numeric_limits<std::int32_t>::min()).raw(), -kMax);
  EXPECT_EQ(Fixed(std::numeric_limits<std::int64_t>::min()).raw(), -kMax);
  EXPECT_EQ(Fixed(std::numeric_limits<std::int64_t>::max()).raw(), kMax);
  EXPECT_EQ(Fixed(std::numeric_limits<std::uint64_t>::max()).raw(), kMax);
  EXPECT_EQ(saturation_counters().convert, 9u);
}

// sin/cos against double over |x| <= 8 rad (J6's ±2π plus margin): the documented maximum
// error of fixed_math.hpp.
TEST(FixedMath, SinCosMaximumError) {
  ffdrive::fixed::reset_saturation_counters();
  double max_sin = 0.0, max_cos = 0.0;
  constexpr int kN = 2'000'000;
  for (int i = 0; i <= kN; ++i) {
    const Fixed x = Fixed::from_raw(-8 * Fixed::kOneRaw + (16 * Fixed::kOneRaw / kN) * i);
    const double xd = static_cast<double>(x);
    max_sin =
        std::max(max_sin, std::abs(static_cast<double>(ffdrive::math::sin(x)) - std::sin(xd)));
    max_cos =
        std::max(max_cos, std::abs(static_cast<double>(ffdrive::math::cos(x)) - std::cos(xd)));
  }
  std::printf("max |sin error| %.3g, max |cos error| %.3g over 2e6 points in [-8, 8] rad\n",
              max_sin, max_cos);
  EXPECT_LE(max_sin, 1e-9);
  EXPECT_LE(max_cos, 1e-9);
  // Exact points of the reduction.
  EXPECT_EQ(ffdrive::math::sin(Fixed(0)).raw(), 0);
  EXPECT_EQ(ffdrive::math::cos(Fixed(0)).raw(), Fixed::kOneRaw);
  EXPECT_EQ(saturation_counters().total(), 0u);
  // Far outside the angle range the reduction still works (no overflow, no saturation).
  EXPECT_NEAR(static_cast<double>(ffdrive::math::sin(Fixed(1e6))), std::sin(1e6), 1e-3);
  EXPECT_EQ(saturation_counters().total(), 0u);
}

TEST(FixedMath, SqrtRelativeErrorAndDomain) {
  ffdrive::fixed::reset_saturation_counters();
  std::mt19937_64 rng(3);
  double worst = 0.0;
  for (int i = 0; i < 200000; ++i) {
    const std::int64_t raw = static_cast<std::int64_t>(rng() >> (1 + rng() % 63));
    const Fixed x = Fixed::from_raw(raw);
    const double exact = std::sqrt(static_cast<double>(raw)) * 65536.0;  // raw units of sqrt
    const double got = static_cast<double>(ffdrive::math::sqrt(x).raw());
    const double err = std::abs(got - exact) / std::max(exact, 1.0);
    worst = std::max(worst, std::max(0.0, std::abs(got - exact) - 1.0) / std::max(exact, 1.0));
    ASSERT_LE(err, std::ldexp(1.0, -31) + 1.0 / std::max(exact, 1.0)) << raw;
  }
  std::printf("sqrt: worst relative error beyond 1 LSB %.3g\n", worst);
  EXPECT_EQ(saturation_counters().total(), 0u);
  EXPECT_EQ(ffdrive::math::sqrt(Fixed(-1)).raw(), 0);
  EXPECT_EQ(saturation_counters().sqrt_domain, 1u);
  EXPECT_EQ(ffdrive::math::sqrt(Fixed(4)).raw(), 2 * Fixed::kOneRaw);
  const double top = std::sqrt(9223372036854775807.0) * 65536.0;
  EXPECT_NEAR(static_cast<double>(ffdrive::math::sqrt(Fixed::from_raw(kMax)).raw()), top,
              top * std::ldexp(1.0, -31));
}

// Eigen matrices of Fixed (NumTraits): products, cross products, transposes as in the RNEA.
TEST(FixedEigen, MatrixOperationsMatchDouble) {
  Eigen::Matrix3d a;
  a << 0.3, -0.2, 0.9, 0.1, 0.5, -0.7, -0.4, 0.8, 0.2;
  const Eigen::Vector3d v(1.5, -2.25, 0.125);
  using M3 = Eigen::Matrix<Fixed, 3, 3>;
  using V3 = Eigen::Matrix<Fixed, 3, 1>;
  const M3 af = a.cast<Fixed>();
  const V3 vf = v.cast<Fixed>();
  const Eigen::Vector3d r1 = a.transpose() * v + v.cross(a * v);
  const V3 f1 = af.transpose() * vf + vf.cross(V3(af * vf));
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(static_cast<double>(f1(i)), r1(i), 1e-8);
  EXPECT_NEAR(static_cast<double>(vf.squaredNorm()), v.squaredNorm(), 1e-9);
  EXPECT_EQ(V3::Zero()(1).raw(), 0);
  EXPECT_EQ(M3::Identity()(2, 2).raw(), Fixed::kOneRaw);
}
