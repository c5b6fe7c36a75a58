// Q15.16, the 32-bit fixed point for an FPU-less drive MCU: its arithmetic against exact
// references, sin/cos and the friction's smooth sign and bump against double, and the RNEA in
// normalised units (robot::ModelUnits) through the tick's feedforward stage against the double
// reference: within 0.2 % of each joint's rated torque over 10^5 envelope states, no range
// event. The range proof: a recording scalar runs the same recursion in the same units and
// reports the largest magnitude any intermediate takes, at the envelope's corners and at the
// stage's input limits; both must stay inside ±2^15 with margin, since + - * do not saturate.

#if defined(__GNUC__) && !defined(__clang__) && !defined(__OPTIMIZE__)
#pragma GCC optimize("O2")
#endif

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>

// ---- a recording scalar: every result's magnitude goes into one global maximum ----
namespace rec {
struct Rec {
  double v = 0.0;
  Rec() = default;
  template <typename T, typename = std::enable_if_t<std::is_arithmetic_v<T>>>
  explicit Rec(T x) : v(static_cast<double>(x)) {}
  explicit operator double() const { return v; }
};
inline double g_max = 0.0;
inline Rec note(double x) {
  g_max = std::max(g_max, std::abs(x));
  return Rec(x);
}
inline Rec operator+(Rec a, Rec b) {
  return note(a.v + b.v);
}
inline Rec operator-(Rec a, Rec b) {
  return note(a.v - b.v);
}
inline Rec operator*(Rec a, Rec b) {
  return note(a.v * b.v);
}
inline Rec operator/(Rec a, Rec b) {
  return note(a.v / b.v);
}
inline Rec operator-(Rec a) {
  return Rec(-a.v);
}
inline Rec& operator+=(Rec& a, Rec b) {
  return a = a + b;
}
inline Rec& operator-=(Rec& a, Rec b) {
  return a = a - b;
}
inline Rec& operator*=(Rec& a, Rec b) {
  return a = a * b;
}
inline bool operator==(Rec a, Rec b) {
  return a.v == b.v;
}
inline bool operator!=(Rec a, Rec b) {
  return a.v != b.v;
}
inline bool operator<(Rec a, Rec b) {
  return a.v < b.v;
}
inline bool operator>(Rec a, Rec b) {
  return a.v > b.v;
}
inline bool operator<=(Rec a, Rec b) {
  return a.v <= b.v;
}
inline bool operator>=(Rec a, Rec b) {
  return a.v >= b.v;
}
}  // namespace rec

namespace Eigen {
template <>
struct NumTraits<rec::Rec> : GenericNumTraits<rec::Rec> {
  using Real = rec::Rec;
  using NonInteger = rec::Rec;
  using Literal = rec::Rec;
  using Nested = rec::Rec;
  enum {
    IsComplex = 0,
    IsInteger = 0,
    IsSigned = 1,
    RequireInitialization = 1,
    ReadCost = 1,
    AddCost = 1,
    MulCost = 1
  };
  static inline rec::Rec epsilon() { return rec::Rec(1e-16); }
  static inline rec::Rec dummy_precision() { return rec::Rec(1e-12); }
  static inline rec::Rec highest() { return rec::Rec(1e300); }
  static inline rec::Rec lowest() { return rec::Rec(-1e300); }
  static inline int digits10() { return 15; }
  static inline int digits() { return 53; }
};
}  // namespace Eigen

// Declared before the core's templates (their qualified math:: calls bind at definition).
namespace ffdrive::math {
inline rec::Rec sin(rec::Rec x) {
  return rec::note(std::sin(x.v));
}
inline rec::Rec cos(rec::Rec x) {
  return rec::note(std::cos(x.v));
}
inline void sincos(rec::Rec x, rec::Rec& s, rec::Rec& c) {
  s = rec::note(std::sin(x.v));
  c = rec::note(std::cos(x.v));
}
inline rec::Rec sqrt(rec::Rec x) {
  return rec::note(std::sqrt(x.v));
}
inline rec::Rec abs(rec::Rec x) {
  return rec::Rec(std::abs(x.v));
}
// As Q15.16 computes them: x = qd / width, then (1 + x² in 64 bits, |x| clamped at 256) the
// result; x and the results are recorded.
inline rec::Rec friction_sign(rec::Rec qd, rec::Rec, rec::Rec inv_eps) {
  const rec::Rec x = qd * inv_eps;
  return rec::note(x.v / std::sqrt(1.0 + x.v * x.v));
}
inline rec::Rec friction_bump(rec::Rec c, rec::Rec qd, rec::Rec, rec::Rec inv_vs) {
  const rec::Rec x = qd * inv_vs;
  return c * rec::note(1.0 / (1.0 + x.v * x.v));
}
}  // namespace ffdrive::math

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "ffdrive/control/feedforward.hpp"
#include "ffdrive/fixed/q16.hpp"
#include "ffdrive/fixed/q16_math.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "ffdrive/traj/angle_q28.hpp"
#include "unit/envelope.hpp"

namespace ffdrive::robot {
template <>
struct ModelUnitsOf<rec::Rec> {
  static constexpr ModelUnits kUnits = ModelUnitsOf<fixed::Q16>::kUnits;
};
}  // namespace ffdrive::robot

using namespace ffdrive;
using fixed::Q16;

namespace {

constexpr double kLsb = 1.0 / 65536.0;

using test::Envelope;
using test::rated_Nm;

JointVec<Q16> to_q16(const JointVec<double>& v) {
  return v.cast<Q16>();
}

}  // namespace

// ---- arithmetic ----

TEST(Q16, ProductIsTheRoundedExactProductAndWrapsOutsideTheRange) {
  std::mt19937_64 rng(7);
  for (int k = 0; k < 300'000; ++k) {
    // Operands whose product fits, and some that do not (the caller's range proof fails there).
    const auto a = static_cast<std::int32_t>(rng());
    const auto b = static_cast<std::int32_t>(rng() >> (k % 2 == 0 ? 40 : 32));
    const __int128 exact = static_cast<__int128>(a) * b;
    const __int128 rounded = (exact + 32768) >> 16;  // half up
    const auto wrapped = static_cast<std::int32_t>(
        static_cast<std::uint32_t>(static_cast<unsigned __int128>(rounded) & 0xFFFFFFFFu));
    ASSERT_EQ((Q16::from_raw(a) * Q16::from_raw(b)).raw(), wrapped) << a << " * " << b;
  }
  // In range: within half an LSB of the real product.
  EXPECT_EQ((Q16(1.5) * Q16(-2.25)).to_double(), -3.375);
  EXPECT_NEAR((Q16(181.0) * Q16(181.0)).to_double(), 32761.0, 0.0);
  EXPECT_EQ((Q16::from_raw(1) * Q16::from_raw(1)).raw(), 0);       // 2^-32 rounds to 0
  EXPECT_EQ((Q16::from_raw(181) * Q16::from_raw(181)).raw(), 0);   // 0.4999 LSB
  EXPECT_EQ((Q16::from_raw(256) * Q16::from_raw(128)).raw(), 1);   // 0.5 LSB: half up
  EXPECT_EQ((Q16::from_raw(-256) * Q16::from_raw(128)).raw(), 0);  // -0.5 LSB: half up
}

TEST(Q16, SumsWrapWithoutUndefinedBehaviour) {
  const Q16 max = Q16::from_raw(Q16::kMaxRaw);
  EXPECT_EQ((max + Q16::from_raw(1)).raw(), std::numeric_limits<std::int32_t>::min());
  EXPECT_EQ((-Q16::from_raw(std::numeric_limits<std::int32_t>::min())).raw(),
            std::numeric_limits<std::int32_t>::min());
  EXPECT_EQ((Q16(3.25) - Q16(5.5)).to_double(), -2.25);
}

TEST(Q16, ConversionsAndDivisionSaturateAndCount) {
  fixed::reset_saturation_counters();
  EXPECT_EQ(Q16(40000.0).raw(), Q16::kMaxRaw);
  EXPECT_EQ(Q16(-1e9).raw(), -Q16::kMaxRaw);
  EXPECT_EQ(Q16(std::nan("")).raw(), 0);
  EXPECT_EQ(Q16(40000).raw(), Q16::kMaxRaw);
  EXPECT_EQ(fixed::saturation_counters().convert, 4u);
  EXPECT_EQ(Q16(0.1).raw(), 6554);  // nearest
  EXPECT_EQ(Q16(-0.1).raw(), -6554);
  EXPECT_EQ((Q16(1) / Q16(3)).raw(), 21845);
  EXPECT_EQ((Q16(-2) / Q16(3)).raw(), -43691);
  EXPECT_EQ((Q16(20000) / Q16(0.5)).raw(), Q16::kMaxRaw);
  EXPECT_EQ(fixed::saturation_counters().div, 1u);
  EXPECT_EQ((Q16(1) / Q16()).raw(), Q16::kMaxRaw);
  EXPECT_EQ((Q16() / Q16()).raw(), 0);
  EXPECT_EQ(fixed::saturation_counters().div_by_zero, 2u);
  EXPECT_EQ(static_cast<std::int32_t>(Q16(-2.75)), -2);
  EXPECT_EQ(static_cast<std::int32_t>(Q16(2.75)), 2);
}

TEST(Q16, BoundedLimitsAndCountsAtTheStageBoundary) {
  fixed::reset_saturation_counters();
  EXPECT_EQ(fixed::bounded(Q16(3.0), Q16(4.0)), Q16(3.0));
  EXPECT_EQ(fixed::bounded(Q16(-4.0), Q16(4.0)), Q16(-4.0));
  EXPECT_EQ(fixed::saturation_counters().bound, 0u);
  EXPECT_EQ(fixed::bounded(Q16(4.5), Q16(4.0)), Q16(4.0));
  EXPECT_EQ(fixed::bounded(Q16(-300.0), Q16(4.0)), Q16(-4.0));
  EXPECT_EQ(fixed::saturation_counters().bound, 2u);
}

// ---- the tick's integer paths: Q3.28 conversions, rates, gains, set-up constants ----

TEST(Q16, Q28ConversionsAreRoundedShifts) {
  EXPECT_EQ(traj::q28_to_rad<Q16>(std::int64_t{1} << 28).raw(), Q16::kOneRaw);
  EXPECT_EQ(traj::q28_to_rad<Q16>(2047).raw(), 0);
  EXPECT_EQ(traj::q28_to_rad<Q16>(2048).raw(), 1);  // half up
  EXPECT_EQ(traj::q28_to_rad<Q16>(-2049).raw(), -1);
  traj::angle_q28 out = 0;
  EXPECT_EQ(traj::rad_to_q28(Q16(-3.25), out), traj::AngleStatus::kOk);
  EXPECT_EQ(out, -3.25 * 268435456.0);
  EXPECT_EQ(traj::rad_to_q28(Q16(8.0), out), traj::AngleStatus::kOutOfRange);
  fixed::reset_saturation_counters();
  EXPECT_EQ(traj::q28_to_rad<Q16>(std::int64_t{1} << 50).raw(), Q16::kMaxRaw);
  EXPECT_EQ(fixed::saturation_counters().bound, 1u);
}

// Rates, gains and set-up constants against the exact product: within half an LSB (the result's
// rounding) plus the constant's rounding to 31 bits (half an LSB of 2^30 relative: ≤ 0.93 LSB at
// the format's edge); beyond the format, ±max and counted.
namespace {
// |got − exact| in LSB, less what the constant's 31-bit mantissa may add at this magnitude.
double excess_lsb(double got, double exact) {
  return std::abs(got - exact) / kLsb - std::abs(exact) / kLsb * std::ldexp(1.0, -31);
}
}  // namespace

TEST(Q16, RatesGainsAndFactorsMatchTheExactProduct) {
  std::mt19937_64 rng(11);
  std::uniform_int_distribution<std::int64_t> step(-40'000'000, 40'000'000);  // ±0.15 rad
  const double ks[] = {1000.0, 1.0 / (12 * 1e-3), 1.0 / (12 * 1e-6), 1.0 / (2 * 1e-3), 1e6};
  double worst = 0.0;
  for (const double k : ks) {
    const traj::Q28Rate<Q16> rate = traj::q28_rate<Q16>(k);
    for (int n = 0; n < 20'000; ++n) {
      const std::int64_t v = step(rng) / (k > 1e5 ? 64 : 1);
      const double exact = static_cast<double>(v) * k / 268435456.0;
      if (std::abs(exact) >= 32767.0)
        continue;
      worst = std::max(worst, excess_lsb(rate(v).to_double(), exact));
    }
  }
  std::uniform_int_distribution<std::int32_t> gain(0, 6000 * 65536);
  for (int n = 0; n < 100'000; ++n) {
    const Q16 kp = Q16::from_raw(gain(rng));
    const std::int64_t e = step(rng) / 16;
    const double exact = kp.to_double() * static_cast<double>(e) / 268435456.0;
    worst = std::max(worst, excess_lsb(traj::q28_gain(kp, e).to_double(), exact));
  }
  std::uniform_int_distribution<std::int32_t> x(-2'000'000'000, 2'000'000'000);
  const double cs[] = {5e-4, 1.25e-7, 0.125, 1.0 / 80.0, 1.0 / 50.0};
  for (const double c : cs) {
    const math::Factor<Q16> f(c);
    for (int n = 0; n < 20'000; ++n) {
      const Q16 v = Q16::from_raw(x(rng));
      worst = std::max(worst, excess_lsb(f.times(v).to_double(), v.to_double() * c));
    }
  }
  const math::Divisor<Q16> gear(Q16(80.0));
  for (int n = 0; n < 20'000; ++n) {
    const Q16 v = Q16::from_raw(x(rng) / 8);
    worst = std::max(worst, excess_lsb(gear.divide(v).to_double(), v.to_double() / 80.0));
  }
  std::printf(
      "rates, gains, factors, divisor: worst %.3f LSB from the exact product beyond the "
      "constant's rounding\n",
      worst);
  EXPECT_LE(worst, 0.5 + 1e-9);
  fixed::reset_saturation_counters();
  const traj::Q28Rate<Q16> per_tick = traj::q28_rate<Q16>(1000.0);
  EXPECT_EQ(per_tick(std::int64_t{1} << 40).raw(), Q16::kMaxRaw);  // input beyond ±2^31 LSB
  EXPECT_NEAR(per_tick(-INT32_MAX).to_double(), -8000.0, 1e-4);    // 8 rad a tick: in range
  const traj::Q28Rate<Q16> per_tick2 = traj::q28_rate<Q16>(1e6);
  EXPECT_EQ(per_tick2(-INT32_MAX).raw(), -Q16::kMaxRaw);  // 8e6 rad/s²: beyond the format
  EXPECT_EQ(fixed::saturation_counters().bound, 2u);
}

// ---- functions ----

TEST(Q16, SinCosWithinTwoLsbOverEightRadians) {
  double worst_s = 0.0, worst_c = 0.0;
  for (std::int32_t raw = -8 * 65536; raw <= 8 * 65536; raw += 1) {
    const Q16 x = Q16::from_raw(raw);
    Q16 s, c;
    math::sincos(x, s, c);
    const double xd = x.to_double();
    worst_s = std::max(worst_s, std::abs(s.to_double() - std::sin(xd)));
    worst_c = std::max(worst_c, std::abs(c.to_double() - std::cos(xd)));
  }
  std::printf("sin/cos over |x| <= 8 rad, every raw value: worst %.2e / %.2e (LSB %.2e)\n", worst_s,
              worst_c, kLsb);
  EXPECT_LE(worst_s, 1.0 * kLsb);
  EXPECT_LE(worst_c, 1.0 * kLsb);
  Q16 s, c;
  math::sincos(Q16(), s, c);
  EXPECT_EQ(s.raw(), 0);
  EXPECT_EQ(c.raw(), Q16::kOneRaw);
}

TEST(Q16, SmoothSignAndBumpWithinOneLsb) {
  double worst_s = 0.0, worst_b = 0.0;
  for (std::int32_t raw = -700 * 65536; raw <= 700 * 65536; raw += 37) {
    const Q16 x = Q16::from_raw(raw);
    const double xd = x.to_double();
    worst_s = std::max(worst_s,
                       std::abs(fixed::smooth_sign(x).to_double() - xd / std::sqrt(1.0 + xd * xd)));
    worst_b = std::max(worst_b, std::abs(fixed::bump(x).to_double() - 1.0 / (1.0 + xd * xd)));
  }
  std::printf("smooth_sign / bump over |x| <= 700: worst %.2e / %.2e (LSB %.2e)\n", worst_s,
              worst_b, kLsb);
  EXPECT_LE(worst_s, 1.0 * kLsb);
  EXPECT_LE(worst_b, 1.1 * kLsb);
  EXPECT_EQ(fixed::smooth_sign(Q16()).raw(), 0);
  EXPECT_EQ(fixed::bump(Q16()).raw(), Q16::kOneRaw);
}

// ---- the RNEA in normalised units ----

namespace {

struct FeedforwardCheck {
  JointVec<double> worst = JointVec<double>::Zero();  // |Q16 - double| / rated
  double peak_Nm = 0.0;
};

FeedforwardCheck check_states(int states, bool gravity_only) {
  Envelope env;
  const auto m_ref = robot::make_rnea_model<double>(env.d);
  robot::RneaData<double> d_ref;
  control::Feedforward<Q16> ff(robot::make_rnea_model<Q16>(env.d));
  const JointVec<double> rated = rated_Nm();
  FeedforwardCheck out;
  JointVec<double> q, qd, qdd;
  for (int k = 0; k < states; ++k) {
    env.draw(q, qd, qdd);
    const JointVec<double> ref = gravity_only ? robot::gravity(m_ref, d_ref, q)
                                              : robot::inverse_dynamics(m_ref, d_ref, q, qd, qdd);
    const JointVec<Q16>& fx =
        gravity_only ? ff.gravity(to_q16(q)) : ff.total(to_q16(q), to_q16(qd), to_q16(qdd));
    for (Eigen::Index j = 0; j < 6; ++j) {
      out.worst(j) = std::max(out.worst(j), std::abs(fx(j).to_double() - ref(j)) / rated(j));
      out.peak_Nm = std::max(out.peak_Nm, std::abs(ref(j)));
    }
  }
  return out;
}

void print_worst(const char* what, const FeedforwardCheck& c) {
  std::printf("%s: worst |Q15.16 - double| / rated per joint [%%]:", what);
  for (Eigen::Index j = 0; j < 6; ++j)
    std::printf(" %.2e", 100.0 * c.worst(j));
  std::printf("; peak |tau| %.1f N m; range events %u\n", c.peak_Nm,
              fixed::saturation_counters().total());
}

}  // namespace

TEST(Q16Dynamics, CompleteFeedforwardWithinRatedTolerance100kStates) {
  fixed::reset_saturation_counters();
  const FeedforwardCheck c = check_states(100'000, false);
  print_worst("complete", c);
  EXPECT_EQ(fixed::saturation_counters().total(), 0u);
  for (Eigen::Index j = 0; j < 6; ++j)
    EXPECT_LE(c.worst(j), 0.002) << "joint " << j;
}

TEST(Q16Dynamics, GravityWithinRatedTolerance) {
  fixed::reset_saturation_counters();
  const FeedforwardCheck c = check_states(20'000, true);
  print_worst("gravity", c);
  EXPECT_EQ(fixed::saturation_counters().total(), 0u);
  for (Eigen::Index j = 0; j < 6; ++j)
    EXPECT_LE(c.worst(j), 0.002) << "joint " << j;
}

namespace {

// The 64 corners of (q, qd, qdd) with qd, qdd scaled: every joint at a limit at once.
template <typename F>
void for_each_corner(double qd_scale, double qdd_scale, F&& f) {
  const auto& d = robot::nominal();
  for (int corner = 0; corner < 64; ++corner) {
    JointVec<double> q, qd, qdd;
    for (Eigen::Index j = 0; j < 6; ++j) {
      const bool hi = ((corner >> j) & 1) != 0;
      q(j) = hi ? d.q_max_rad(j) : d.q_min_rad(j);
      qd(j) = (hi ? 1.0 : -1.0) * qd_scale * d.qd_max_rad_s(j);
      qdd(j) =
          (((corner >> ((j + 3) % 6)) & 1) != 0 ? 1.0 : -1.0) * qdd_scale * d.qdd_max_rad_s2(j);
    }
    f(q, qd, qdd);
  }
}

// Largest magnitude of any intermediate of the normalised recursion over the corners.
double recorded_range(double qd_scale, double qdd_scale) {
  const auto& d = robot::nominal();
  const auto m = robot::make_rnea_model<rec::Rec>(d);
  robot::RneaData<rec::Rec> data;
  const robot::ModelUnits u = robot::kModelUnits<Q16>;
  rec::g_max = 0.0;
  for_each_corner(qd_scale, qdd_scale, [&](auto q, auto qd, auto qdd) {
    JointVec<rec::Rec> qr, qdr, qddr;
    for (Eigen::Index j = 0; j < 6; ++j) {
      qr(j) = rec::Rec(q(j));
      // limits: every joint at the stage's input limits (RneaModel::input_limit_qd/qdd).
      qdr(j) = rec::Rec(qd(j) * u.velocity());
      qddr(j) = rec::Rec(qdd(j) * u.acceleration());
    }
    robot::inverse_dynamics(m, data, qr, qdr, qddr);
    robot::gravity(m, data, qr);
  });
  return rec::g_max;
}

}  // namespace

TEST(Q16Dynamics, EnvelopeCornersAccurateNoRangeEvent) {
  const auto& d = robot::nominal();
  const auto m_ref = robot::make_rnea_model<double>(d);
  robot::RneaData<double> d_ref;
  control::Feedforward<Q16> ff(robot::make_rnea_model<Q16>(d));
  const JointVec<double> rated = rated_Nm();
  fixed::reset_saturation_counters();
  double worst = 0.0;
  for_each_corner(1.0, 1.0, [&](auto q, auto qd, auto qdd) {
    const JointVec<double> ref = robot::inverse_dynamics(m_ref, d_ref, q, qd, qdd);
    const JointVec<Q16>& fx = ff.total(to_q16(q), to_q16(qd), to_q16(qdd));
    for (Eigen::Index j = 0; j < 6; ++j) {
      worst = std::max(worst, std::abs(fx(j).to_double() - ref(j)) / rated(j));
      EXPECT_LE(std::abs(fx(j).to_double() - ref(j)), 0.002 * rated(j));
    }
  });
  std::printf("corners: worst %.2e %% of rated\n", 100.0 * worst);
  EXPECT_EQ(fixed::saturation_counters().total(), 0u);
}

// The range proof of the wrapping arithmetic: the largest intermediate of the recursion, in the
// units Q15.16 runs it in, at the envelope's corners, at what the queue lets through (q̇* up to
// 1.67 qd_max, q̈* up to 22 qdd_max: docs/fixed-point.md) and at the stage's input limits.
TEST(Q16Dynamics, EveryIntermediateInsideTheFormatAtTheInputLimits) {
  const double corners = recorded_range(1.0, 1.0);
  const double queue = recorded_range(1.67, 22.0);
  const double limits = recorded_range(robot::kInputLimitQd, robot::kInputLimitQdd);
  std::printf(
      "largest |intermediate| in model units: corners %.0f, queue's worst %.0f, input "
      "limits %.0f (format 32768)\n",
      corners, queue, limits);
  EXPECT_LT(corners, 32768.0 / 16.0);
  EXPECT_LT(queue, 32768.0 / 2.0);
  EXPECT_LT(limits, 32768.0 / 1.5);
}

// Inputs beyond the stage's limits are limited and counted; the torques are those of the
// limited inputs.
TEST(Q16Dynamics, InputsBeyondTheLimitsAreBoundedAndCounted) {
  const auto& d = robot::nominal();
  control::Feedforward<Q16> ff(robot::make_rnea_model<Q16>(d));
  JointVec<double> q = 0.5 * (d.q_min_rad + d.q_max_rad);
  const JointVec<double> qd_limit = robot::kInputLimitQd * d.qd_max_rad_s;
  const JointVec<double> qdd_limit = robot::kInputLimitQdd * d.qdd_max_rad_s2;
  // Just past every limit, half of them negative.
  JointVec<double> qd = 1.01 * qd_limit, qdd = -1.01 * qdd_limit;
  qd.head<3>() *= -1.0;
  qdd.head<3>() *= -1.0;
  fixed::reset_saturation_counters();
  const JointVec<Q16> over = ff.total(to_q16(q), to_q16(qd), to_q16(qdd));
  EXPECT_EQ(fixed::saturation_counters().bound, 12u);
  // What the double recursion gives at exactly the limits, to the usual tolerance.
  JointVec<double> qd_at = qd_limit, qdd_at = -qdd_limit;
  qd_at.head<3>() *= -1.0;
  qdd_at.head<3>() *= -1.0;
  const auto m_ref = robot::make_rnea_model<double>(d);
  robot::RneaData<double> d_ref;
  const JointVec<double> ref = robot::inverse_dynamics(m_ref, d_ref, q, qd_at, qdd_at);
  const JointVec<double> rated = rated_Nm();
  for (Eigen::Index j = 0; j < 6; ++j)
    EXPECT_NEAR(over(j).to_double(), ref(j), 0.002 * rated(j)) << "joint " << j;
}
