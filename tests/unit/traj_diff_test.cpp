// Five-point difference window Q_c (firmware/include/ffdrive/traj/diff_window.hpp): exactness
// on polynomials, fourth-order convergence, the end rules of paper §3.3 and the 2-tick lookahead.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <vector>

#include "ffdrive/fixed/fixed.hpp"
#include "ffdrive/traj/diff_window.hpp"

namespace {

using ffdrive::JointVec;
using ffdrive::kNumJoints;
using ffdrive::traj::DiffOutput;
using ffdrive::traj::DiffRule;
using ffdrive::traj::DiffSums;
using ffdrive::traj::DiffWindow;
using ffdrive::traj::five_point_sums;
using ffdrive::traj::JointVecQ28;
using ffdrive::traj::QueuedPoint;
using ffdrive::traj::rad_to_q28;
using ffdrive::traj::RingStatus;
using ffdrive::traj::SpscRing;
using ffdrive::traj::three_point_sums;
using ffdrive::traj::WindowStatus;

constexpr double kT = 1e-3;
constexpr double kLsb = 1.0 / 268435456.0;

// Integer polynomial p(i) = Σ c_k i^k in Q3.28 LSB, with its exact derivatives in LSB/tick^n.
struct Poly {
  std::vector<std::int64_t> c;
  std::int64_t at(std::int64_t i) const {
    std::int64_t r = 0, p = 1;
    for (std::int64_t ck : c) {
      r += ck * p;
      p *= i;
    }
    return r;
  }
  std::int64_t d1(std::int64_t i) const {
    std::int64_t r = 0, p = 1;
    for (std::size_t k = 1; k < c.size(); ++k) {
      r += static_cast<std::int64_t>(k) * c[k] * p;
      p *= i;
    }
    return r;
  }
  std::int64_t d2(std::int64_t i) const {
    std::int64_t r = 0, p = 1;
    for (std::size_t k = 2; k < c.size(); ++k) {
      r += static_cast<std::int64_t>(k * (k - 1)) * c[k] * p;
      p *= i;
    }
    return r;
  }
};

JointVecQ28 point(const Poly& p, std::int64_t i) {
  // Joint k carries p(i) + k·1e6 LSB so the joints are told apart.
  JointVecQ28 q;
  for (Eigen::Index k = 0; k < 6; ++k) {
    q(k) = static_cast<std::int32_t>(p.at(i) + k * 1000000);
  }
  return q;
}

// Coefficients chosen to stay inside int32 over i ∈ [-10, 10].
const Poly kDeg4{{1000, -70000, 3000, -200, 17}};
const Poly kDeg5{{1000, -70000, 3000, -200, 17, 3}};
const Poly kDeg6{{1000, -70000, 3000, -200, 17, 3, 1}};

TEST(TrajDiff, FivePointSumsAreExactOnPolynomials) {
  for (std::int64_t i = -5; i <= 5; ++i) {
    for (const Poly* p : {&kDeg4, &kDeg5}) {
      const DiffSums s = five_point_sums(point(*p, i - 2), point(*p, i - 1), point(*p, i),
                                         point(*p, i + 1), point(*p, i + 2));
      if (p == &kDeg4) {
        EXPECT_EQ(s.d1(0), 12 * p->d1(i)) << "first derivative exact up to degree 4, i=" << i;
      }
      EXPECT_EQ(s.d2(0), 12 * p->d2(i)) << "second derivative exact up to degree 5, i=" << i;
      EXPECT_EQ(s.d2(5), 12 * p->d2(i)) << "offsets cancel";
    }
    // One degree higher is not exact: the test can tell.
    const DiffSums s5 = five_point_sums(point(kDeg5, i - 2), point(kDeg5, i - 1), point(kDeg5, i),
                                        point(kDeg5, i + 1), point(kDeg5, i + 2));
    EXPECT_NE(s5.d1(0), 12 * kDeg5.d1(i));
    const DiffSums s6 = five_point_sums(point(kDeg6, i - 2), point(kDeg6, i - 1), point(kDeg6, i),
                                        point(kDeg6, i + 1), point(kDeg6, i + 2));
    EXPECT_NE(s6.d2(0), 12 * kDeg6.d2(i));
  }
}

// Runs a whole trajectory through a window, one point per tick, then drains it.
std::vector<std::pair<WindowStatus, DiffOutput<double>>> run(const std::vector<JointVecQ28>& q,
                                                             double period_s, int extra = 3) {
  DiffWindow<double> w(period_s);
  std::vector<std::pair<WindowStatus, DiffOutput<double>>> out;
  for (std::size_t i = 0; i < q.size(); ++i) {
    QueuedPoint p{q[i], i + 1 == q.size()};
    DiffOutput<double> o;
    const WindowStatus st = w.step(&p, o);
    out.emplace_back(st, o);
  }
  for (int k = 0; k < extra; ++k) {
    DiffOutput<double> o;
    const WindowStatus st = w.step(nullptr, o);
    out.emplace_back(st, o);
  }
  return out;
}

TEST(TrajDiff, WindowIsExactOnPolynomialsAtInteriorPoints) {
  std::vector<JointVecQ28> q;
  for (std::int64_t i = -10; i <= 10; ++i) {
    q.push_back(point(kDeg5, i));
  }
  std::vector<JointVecQ28> q4;
  for (std::int64_t i = -10; i <= 10; ++i) {
    q4.push_back(point(kDeg4, i));
  }
  const auto out5 = run(q, kT);
  const auto out4 = run(q4, kT);
  int interior = 0;
  for (std::size_t k = 0; k < out5.size(); ++k) {
    if (out5[k].first != WindowStatus::kOk || out5[k].second.rule != DiffRule::kCentral) {
      continue;
    }
    ++interior;
    const std::int64_t i = static_cast<std::int64_t>(out5[k].second.index) - 10;
    const double qdd_exact = static_cast<double>(kDeg5.d2(i)) * kLsb / (kT * kT);
    EXPECT_NEAR(out5[k].second.qdd_rad_s2(0), qdd_exact, 1e-12 * std::abs(qdd_exact) + 1e-9);
    const double qd_exact = static_cast<double>(kDeg4.d1(i)) * kLsb / kT;
    EXPECT_NEAR(out4[k].second.qd_rad_s(0), qd_exact, 1e-12 * std::abs(qd_exact) + 1e-12);
    const double qdd4 = static_cast<double>(kDeg4.d2(i)) * kLsb / (kT * kT);
    EXPECT_NEAR(out4[k].second.qdd_rad_s2(3), qdd4, 1e-12 * std::abs(qdd4) + 1e-9);
  }
  EXPECT_EQ(interior, 21 - 4);
}

// Error of the window at t0 = `half`·T on q = 7 sin(ωt) + 0.3 for period T.
std::pair<double, double> sine_error(double period_s, int half) {
  const double w = 20.0, t0 = half * period_s, A = 7.0;
  std::vector<JointVecQ28> q;
  for (int i = 0; i <= 2 * half; ++i) {
    JointVec<double> r = JointVec<double>::Constant(A * std::sin(w * i * period_s) + 0.3);
    JointVecQ28 qq;
    EXPECT_EQ(rad_to_q28(r, qq), ffdrive::traj::AngleStatus::kOk);
    q.push_back(qq);
  }
  const auto out = run(q, period_s);
  for (const auto& [st, o] : out) {
    if (st == WindowStatus::kOk && static_cast<int>(o.index) == half) {
      return {std::abs(o.qd_rad_s(0) - A * w * std::cos(w * t0)),
              std::abs(o.qdd_rad_s2(0) + A * w * w * std::sin(w * t0))};
    }
  }
  ADD_FAILURE() << "point not found";
  return {0, 0};
}

TEST(TrajDiff, FourthOrderConvergence) {
  // ωT = 0.4 and 0.2 (T = 20 ms, 10 ms at ω = 20 rad/s), both at t0 = 0.2 s: there the
  // truncation error (q̈: ~Aω⁶T⁴/90 ≈ 2e-3 rad/s² at 10 ms) is 20× the Q3.28 rounding
  // (~1e-8 rad / T²), and the exact ratio of the two truncation errors is 15.8 (q̇), 15.9 (q̈).
  const auto e1 = sine_error(20e-3, 10);
  const auto e2 = sine_error(10e-3, 20);
  const double r1 = e1.first / e2.first, r2 = e1.second / e2.second;
  RecordProperty("qd_error_ratio", std::to_string(r1));
  RecordProperty("qdd_error_ratio", std::to_string(r2));
  EXPECT_NEAR(r1, 16.0, 2.0) << e1.first << " / " << e2.first;
  EXPECT_NEAR(r2, 16.0, 2.0) << e1.second << " / " << e2.second;
}

TEST(TrajDiff, EndRulesAndTwoTickLookahead) {
  // 10 points of a cubic: check every output tick against the paper's rules.
  constexpr int N = 10;
  const Poly p{{5000, 300000, -20000, 900}};
  std::vector<JointVecQ28> q;
  for (int i = 0; i < N; ++i) {
    q.push_back(point(p, i));
  }
  const auto out = run(q, kT, 4);
  ASSERT_EQ(out.size(), static_cast<std::size_t>(N + 4));
  // Ticks 0 and 1: filling, holding the first point with zero derivatives.
  for (int k = 0; k < 2; ++k) {
    EXPECT_EQ(out[k].first, WindowStatus::kFilling);
    EXPECT_EQ(out[k].second.q_q28, q[0]);
    EXPECT_TRUE(out[k].second.qd_rad_s.isZero(0.0));
    EXPECT_TRUE(out[k].second.qdd_rad_s2.isZero(0.0));
  }
  // Ticks 2 .. N+1: point k-2.
  for (int k = 2; k < N + 2; ++k) {
    const int j = k - 2;
    const auto& [st, o] = out[k];
    ASSERT_EQ(st, WindowStatus::kOk) << k;
    EXPECT_EQ(static_cast<int>(o.index), j) << "2-tick lookahead";
    EXPECT_EQ(o.q_q28, q[j]);
    const double q_jm1 = j > 0 ? static_cast<double>(p.at(j - 1)) : 0.0;
    const double q_j = static_cast<double>(p.at(j));
    const double q_jp1 = j + 1 < N ? static_cast<double>(p.at(j + 1)) : 0.0;
    if (j == 0 || j == N - 1) {
      EXPECT_EQ(o.rule, j == 0 ? DiffRule::kFirst : DiffRule::kLast);
      EXPECT_TRUE(o.qd_rad_s.isZero(0.0)) << j;
      EXPECT_TRUE(o.qdd_rad_s2.isZero(0.0)) << j;
    } else if (j == 1 || j == N - 2) {
      EXPECT_EQ(o.rule, j == 1 ? DiffRule::kSecond : DiffRule::kSecondToLast);
      // eq. 28/30 and 29/31.
      const double qd = (q_jp1 - q_jm1) * kLsb / (2 * kT);
      const double qdd = ((q_jp1 - q_j) / kT - (q_j - q_jm1) / kT) * kLsb / kT;
      EXPECT_NEAR(o.qd_rad_s(0), qd, 1e-12 * std::abs(qd));
      EXPECT_NEAR(o.qdd_rad_s2(2), qdd, 1e-12 * std::abs(qdd));
    } else {
      EXPECT_EQ(o.rule, DiffRule::kCentral);
      const double qd = static_cast<double>(p.d1(j)) * kLsb / kT;  // exact for a cubic
      EXPECT_NEAR(o.qd_rad_s(0), qd, 1e-12 * std::abs(qd));
    }
  }
  // Then idle, holding the last point.
  for (int k = N + 2; k < N + 4; ++k) {
    EXPECT_EQ(out[k].first, WindowStatus::kIdle);
    EXPECT_EQ(out[k].second.q_q28, q[N - 1]);
    EXPECT_EQ(out[k].second.rule, DiffRule::kHold);
    EXPECT_TRUE(out[k].second.qd_rad_s.isZero(0.0));
  }
}

TEST(TrajDiff, ShortTrajectoriesUseOnlyEndRules) {
  const Poly p{{0, 1000000}};  // a ramp
  for (int n = 1; n <= 5; ++n) {
    std::vector<JointVecQ28> q;
    for (int i = 0; i < n; ++i) {
      q.push_back(point(p, i));
    }
    const auto out = run(q, kT, 3);
    std::vector<DiffRule> rules;
    for (std::size_t k = 0; k < out.size(); ++k) {
      if (out[k].first == WindowStatus::kOk) {
        EXPECT_EQ(out[k].second.index, rules.size()) << "n=" << n;
        EXPECT_EQ(k, rules.size() + 2) << "constant 2-tick lookahead, n=" << n;
        rules.push_back(out[k].second.rule);
        if (out[k].second.rule == DiffRule::kSecond ||
            out[k].second.rule == DiffRule::kSecondToLast) {
          EXPECT_NEAR(out[k].second.qd_rad_s(0), 1e6 * kLsb / kT, 1e-9);
          EXPECT_NEAR(out[k].second.qdd_rad_s2(0), 0.0, 1e-9);
        }
      }
    }
    ASSERT_EQ(rules.size(), static_cast<std::size_t>(n));
    EXPECT_EQ(rules.front(), DiffRule::kFirst);
    if (n >= 2) {
      EXPECT_EQ(rules.back(), DiffRule::kLast);
    }
    if (n == 3) {
      EXPECT_EQ(rules[1], DiffRule::kSecond);  // second and second-to-last at once
    }
    if (n == 4) {
      EXPECT_EQ(rules[1], DiffRule::kSecond);
      EXPECT_EQ(rules[2], DiffRule::kSecondToLast);
    }
    if (n == 5) {
      EXPECT_EQ(rules[2], DiffRule::kCentral);
    }
  }
}

TEST(TrajDiff, StarvationIsReportedAndDoesNotShiftThePoints) {
  const Poly p{{0, 1000000, 5000}};
  DiffWindow<double> w(kT);
  std::vector<DiffOutput<double>> ok;
  int starved = 0;
  for (int i = 0; i < 12; ++i) {
    if (i == 6) {  // the producer misses one tick
      DiffOutput<double> o;
      EXPECT_EQ(w.step(nullptr, o), WindowStatus::kStarved);
      ASSERT_FALSE(ok.empty());
      EXPECT_EQ(o.index, ok.back().index) << "repeats the previous output";
      ++starved;
    }
    QueuedPoint qp{point(p, i), i == 11};
    DiffOutput<double> o;
    if (w.step(&qp, o) == WindowStatus::kOk) {
      ok.push_back(o);
    }
  }
  for (int k = 0; k < 2; ++k) {
    DiffOutput<double> o;
    if (w.step(nullptr, o) == WindowStatus::kOk) {
      ok.push_back(o);
    }
  }
  EXPECT_EQ(starved, 1);
  ASSERT_EQ(ok.size(), 12u);
  for (std::size_t j = 2; j + 2 < ok.size(); ++j) {
    EXPECT_EQ(ok[j].index, j);
    EXPECT_NEAR(ok[j].qd_rad_s(0),
                static_cast<double>(p.d1(static_cast<std::int64_t>(j))) * kLsb / kT, 1e-9);
  }
}

TEST(TrajDiff, RingFedTrajectoriesBackToBack) {
  // Two trajectories queued without a gap: the second must start only after the first drained.
  SpscRing<QueuedPoint, 32> ring;
  for (int i = 0; i < 6; ++i) {
    ASSERT_EQ(ring.push(QueuedPoint{JointVecQ28::Constant(100 * i), i == 5}), RingStatus::kOk);
  }
  for (int i = 0; i < 4; ++i) {
    ASSERT_EQ(ring.push(QueuedPoint{JointVecQ28::Constant(-7 - i), i == 3}), RingStatus::kOk);
  }
  DiffWindow<double> w(kT);
  std::vector<std::int32_t> seen;
  for (int k = 0; k < 20; ++k) {
    DiffOutput<double> o;
    const WindowStatus st = w.tick(ring, o);
    ASSERT_NE(st, WindowStatus::kInputWhileDraining);
    ASSERT_NE(st, WindowStatus::kStarved);
    if (st == WindowStatus::kOk) {
      seen.push_back(o.q_q28(0));
    }
  }
  const std::vector<std::int32_t> expect = {0, 100, 200, 300, 400, 500, -7, -8, -9, -10};
  EXPECT_EQ(seen, expect);
  // Offering input while draining is refused, not swallowed.
  DiffWindow<double> w2(kT);
  DiffOutput<double> o;
  QueuedPoint last{JointVecQ28::Zero(), true};
  ASSERT_EQ(w2.step(&last, o), WindowStatus::kFilling);
  EXPECT_FALSE(w2.wants_input());
  QueuedPoint extra{JointVecQ28::Constant(1), false};
  EXPECT_EQ(w2.step(&extra, o), WindowStatus::kInputWhileDraining);
}

TEST(TrajDiff, IntegerDifferencesRemoveFloatRoundingNoise) {
  // A constant-velocity ramp near 3 rad (2 rad/s): q̈ must be exactly zero in float, because
  // the sums are taken on Q3.28 integers. Differencing float angles directly is not.
  DiffWindow<float> w(1e-3f);
  float worst_window = 0.0f, worst_float = 0.0f;
  std::vector<float> qf;
  for (int i = 0; i < 200; ++i) {
    // 3 rad + 2 rad/s · i·T, exactly linear in LSB so the true q̈ is exactly 0.
    const JointVecQ28 lin = JointVecQ28::Constant(805306368 + 536871 * i);
    QueuedPoint p{lin, i == 199};
    DiffOutput<float> o;
    if (w.step(&p, o) == WindowStatus::kOk && o.rule == DiffRule::kCentral) {
      worst_window = std::max(worst_window, std::abs(o.qdd_rad_s2(0)));
    }
    qf.push_back(static_cast<float>(805306368 + 536871 * i) * static_cast<float>(kLsb));
  }
  for (std::size_t i = 2; i + 2 < qf.size(); ++i) {
    const float d2 =
        (-qf[i + 2] + 16.0f * qf[i + 1] - 30.0f * qf[i] + 16.0f * qf[i - 1] - qf[i - 2]) /
        (12.0f * 1e-6f);
    worst_float = std::max(worst_float, std::abs(d2));
  }
  EXPECT_EQ(worst_window, 0.0f);
  EXPECT_GT(worst_float, 0.01f) << "float differences of angles near 3 rad are noisy";
  RecordProperty("float_angle_qdd_noise_rad_s2", std::to_string(worst_float));
}

}  // namespace

namespace {

TEST(TrajDiff, FixedPointWindowMatchesDouble) {
  // The M3 variant's Q31.32 scalar: same integer sums, scaled in fixed point.
  using ffdrive::fixed::Fixed;
  DiffWindow<Fixed> wf(1e-3);
  DiffWindow<double> wd(1e-3);
  double worst_qd = 0.0, worst_qdd = 0.0;
  for (int i = 0; i < 300; ++i) {
    JointVec<double> r;
    for (Eigen::Index j = 0; j < 6; ++j) {
      r(j) = 2.5 * std::sin(3.0 * i * 1e-3 + static_cast<double>(j)) - 0.5 * static_cast<double>(j);
    }
    QueuedPoint p;
    ASSERT_EQ(rad_to_q28(r, p.q_q28), ffdrive::traj::AngleStatus::kOk);
    p.last = i == 299;
    DiffOutput<Fixed> of;
    DiffOutput<double> od;
    const WindowStatus sf = wf.step(&p, of);
    ASSERT_EQ(sf, wd.step(&p, od));
    if (sf == WindowStatus::kOk) {
      ASSERT_EQ(of.rule, od.rule);
      for (Eigen::Index j = 0; j < 6; ++j) {
        worst_qd = std::max(worst_qd, std::abs(of.qd_rad_s(j).to_double() - od.qd_rad_s(j)));
        worst_qdd = std::max(worst_qdd, std::abs(of.qdd_rad_s2(j).to_double() - od.qdd_rad_s2(j)));
      }
    }
  }
  // T = 1e-3 s itself is 7e-8 relative off in Q31.32 (4294967 LSB), i.e. ~5e-7 rad/s at the
  // 7.5 rad/s of this signal; the sums are exact, so that is the whole difference.
  EXPECT_LT(worst_qd, 1e-6);
  EXPECT_LT(worst_qdd, 1e-4);
  RecordProperty("fixed_vs_double_qdd_rad_s2", std::to_string(worst_qdd));
}

TEST(TrajDiff, FixedPointAngleConversion) {
  using ffdrive::fixed::Fixed;
  ffdrive::traj::angle_q28 q = 0;
  ASSERT_EQ(rad_to_q28(Fixed(1.0), q), ffdrive::traj::AngleStatus::kOk);
  EXPECT_EQ(q, 268435456);
  ASSERT_EQ(rad_to_q28(Fixed(-6.283185307179586), q), ffdrive::traj::AngleStatus::kOk);
  EXPECT_NEAR(ffdrive::traj::q28_to_rad<double>(q), -6.283185307179586, kLsb);
  EXPECT_EQ(rad_to_q28(Fixed(8.5), q), ffdrive::traj::AngleStatus::kOutOfRange);
  EXPECT_EQ(ffdrive::traj::q28_to_rad<Fixed>(q).to_double(), ffdrive::traj::q28_to_rad<double>(q));
}

}  // namespace
