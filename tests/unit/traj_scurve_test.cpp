// S-curve speed profile (firmware/include/ffdrive/traj/scurve.hpp): limits never exceeded,
// exact arrival, and durations equal to the analytic minimum time of the seven-segment profile.

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <vector>

#include "ffdrive/fixed/fixed.hpp"
#include "ffdrive/traj/scurve.hpp"

namespace {

using ffdrive::traj::SCurve;
using ffdrive::traj::SCurveCase;
using ffdrive::traj::SCurveLimits;
using ffdrive::traj::SCurveStatus;

// The paper's limits in SI: 1500 mm/s, 50 000 mm/s², j = 50·a.
constexpr SCurveLimits<double> kPaper{1.5, 50.0, 2500.0};

// Independent reference: the minimum time of a rest-to-rest jerk-limited move is reached by
// the largest peak velocity v_p ≤ v_max whose acceleration-plus-deceleration distance fits in D.
// Distance to reach v_p from rest, with |a| ≤ a, |jerk| ≤ j, and the time it takes:
struct Accel {
  double dist_m;
  double time_s;
  double tj_s;
  double ta_s;
};
Accel accel_to(double vp, double a, double j) {
  if (vp * j >= a * a) {
    const double tj = a / j, ta = vp / a - a / j;
    return {vp * (vp / a + a / j) / 2.0, 2.0 * tj + ta, tj, ta};
  }
  const double tj = std::sqrt(vp / j);
  return {vp * tj, 2.0 * tj, tj, 0.0};
}
struct Reference {
  double total_s;
  std::array<double, 7> phases_s;
};
Reference reference_time(double d, const SCurveLimits<double>& l) {
  double vp = l.v_max_m_s;
  if (2.0 * accel_to(vp, l.a_max_m_s2, l.j_max_m_s3).dist_m > d) {
    // Bisection on the peak velocity: the distance is increasing in v_p.
    double lo = 0.0, hi = l.v_max_m_s;
    for (int i = 0; i < 200; ++i) {
      const double mid = 0.5 * (lo + hi);
      (2.0 * accel_to(mid, l.a_max_m_s2, l.j_max_m_s3).dist_m > d ? hi : lo) = mid;
    }
    vp = 0.5 * (lo + hi);
  }
  const Accel acc = accel_to(vp, l.a_max_m_s2, l.j_max_m_s3);
  const double tv = std::max(0.0, (d - 2.0 * acc.dist_m) / vp);
  return {2.0 * acc.time_s + tv, {acc.tj_s, acc.ta_s, acc.tj_s, tv, acc.tj_s, acc.ta_s, acc.tj_s}};
}

std::vector<double> test_distances(const SCurveLimits<double>& l) {
  std::vector<double> d;
  for (double x = 1e-7; x < 20.0; x *= 1.37) {  // 1e-7 m .. 20 m, log-spaced
    d.push_back(x);
  }
  const double a = l.a_max_m_s2, j = l.j_max_m_s3, v = l.v_max_m_s;
  const double d_no_cruise = 2.0 * accel_to(v, a, j).dist_m;  // v_max just reached
  const double d_a_reached = 2.0 * a * a * a / (j * j);       // a_max just reached
  for (double b : {d_no_cruise, d_a_reached}) {
    for (double f : {0.999999, 1.0, 1.000001}) {
      d.push_back(b * f);
    }
  }
  return d;
}

// Fixed sets of limits: the paper's, one where a_max is never reached (v·j < a²), one stiff.
const std::array<SCurveLimits<double>, 3> kLimitSets = {
    kPaper, SCurveLimits<double>{0.5, 50.0, 2500.0}, SCurveLimits<double>{2.0, 10.0, 1.0e5}};

TEST(TrajSCurve, DurationsEqualAnalyticMinimumTime) {
  int cases[5] = {0, 0, 0, 0, 0};
  for (const auto& lim : kLimitSets) {
    for (double d : test_distances(lim)) {
      SCurve<double> c;
      ASSERT_EQ(SCurve<double>::plan(d, lim, c), SCurveStatus::kOk);
      const Reference ref = reference_time(d, lim);
      EXPECT_NEAR(c.duration_s(), ref.total_s, 1e-6) << "D = " << d;
      const auto ph = c.phase_durations_s();
      double sum = 0.0;
      for (std::size_t i = 0; i < 7; ++i) {
        EXPECT_NEAR(ph[i], ref.phases_s[i], 1e-6) << "D = " << d << " phase " << i + 1;
        EXPECT_GE(ph[i], 0.0);
        sum += ph[i];
      }
      EXPECT_NEAR(sum, c.duration_s(), 1e-12);
      ++cases[static_cast<int>(c.profile_case())];
    }
  }
  // Every shape was exercised: full, v_max without a_max, a_max without v_max, jerk only.
  for (int k = 1; k < 5; ++k) {
    EXPECT_GT(cases[k], 0) << "case " << k;
  }
}

TEST(TrajSCurve, PaperLimitsGiveTheExpectedFullProfile) {
  // 0.3 m at the paper's limits: t_j = a/j = 20 ms, t_a = v/a − a/j = 10 ms,
  // acceleration distance v(v/a + a/j)/2 = 37.5 mm, cruise (0.3 − 0.075)/1.5 = 150 ms.
  SCurve<double> c;
  ASSERT_EQ(SCurve<double>::plan(0.3, kPaper, c), SCurveStatus::kOk);
  EXPECT_EQ(c.profile_case(), SCurveCase::kFull);
  const auto ph = c.phase_durations_s();
  EXPECT_NEAR(ph[0], 0.020, 1e-12);
  EXPECT_NEAR(ph[1], 0.010, 1e-12);
  EXPECT_NEAR(ph[3], 0.150, 1e-12);
  EXPECT_NEAR(c.duration_s(), 0.250, 1e-12);
}

TEST(TrajSCurve, SampledProfilesStayWithinLimitsAndEndOnTarget) {
  constexpr double kRel = 1e-9;
  for (const auto& lim : kLimitSets) {
    for (double d : test_distances(lim)) {
      SCurve<double> c;
      ASSERT_EQ(SCurve<double>::plan(d, lim, c), SCurveStatus::kOk);
      const double T = c.duration_s();
      constexpr int kSamples = 1500;
      const double h = T / kSamples;
      double s_prev = 0.0, v_prev = 0.0, a_prev = 0.0;
      for (int k = 0; k <= kSamples + 5; ++k) {
        const double t = k * h;
        const auto s = c.sample(t);
        ASSERT_LE(s.v_m_s, lim.v_max_m_s * (1 + kRel)) << "D = " << d << " t = " << t;
        ASSERT_GE(s.v_m_s, -lim.v_max_m_s * kRel);
        ASSERT_LE(std::abs(s.a_m_s2), lim.a_max_m_s2 * (1 + kRel)) << "D = " << d;
        ASSERT_LE(std::abs(s.j_m_s3), lim.j_max_m_s3 * (1 + kRel)) << "D = " << d;
        ASSERT_GE(s.s_m, s_prev - 1e-15) << "monotone, D = " << d;
        ASSERT_LE(s.s_m, d);
        if (k > 0 && t <= T) {
          // The reported rates are those of the sampled motion (mean-value bounds per step).
          const double hs = std::min(h, t - (k - 1) * h);
          const double vmean = (s.s_m - s_prev) / hs;
          // Slack: a few ulps of the differenced quantity, divided by the step.
          ASSERT_LE(vmean, lim.v_max_m_s * (1 + kRel) + 1e-14 * d / hs) << "D = " << d;
          ASSERT_LE(std::abs(s.v_m_s - v_prev) / hs, lim.a_max_m_s2 * (1 + kRel) + 1e-14 / hs);
          ASSERT_LE(std::abs(s.a_m_s2 - a_prev) / hs, lim.j_max_m_s3 * (1 + kRel) + 1e-12 / hs);
        }
        s_prev = s.s_m;
        v_prev = s.v_m_s;
        a_prev = s.a_m_s2;
      }
      const auto end = c.sample(T);
      EXPECT_EQ(end.s_m, d) << "exactly on target";
      EXPECT_EQ(end.v_m_s, 0.0);
      EXPECT_EQ(end.a_m_s2, 0.0);
      EXPECT_EQ(c.sample(T + 1.0).s_m, d);
      EXPECT_EQ(c.sample(0.0).s_m, 0.0);
      // Symmetric halves meet: s(T/2) is the midpoint.
      EXPECT_NEAR(c.sample(T / 2).s_m, d / 2, 1e-12 * (1 + d));
    }
  }
}

TEST(TrajSCurve, VelocityIsTheDerivativeOfPosition) {
  SCurve<double> c;
  ASSERT_EQ(SCurve<double>::plan(0.2, kPaper, c), SCurveStatus::kOk);
  const double h = 1e-6;
  for (double t = 0.001; t < c.duration_s() - 0.001; t += 0.0007) {
    const double v_fd = (c.sample(t + h).s_m - c.sample(t - h).s_m) / (2 * h);
    const double a_fd = (c.sample(t + h).v_m_s - c.sample(t - h).v_m_s) / (2 * h);
    EXPECT_NEAR(c.sample(t).v_m_s, v_fd, 1e-6) << t;
    EXPECT_NEAR(c.sample(t).a_m_s2, a_fd, 5e-3) << t;
  }
}

TEST(TrajSCurve, RefusesBadInput) {
  SCurve<double> c;
  EXPECT_EQ(SCurve<double>::plan(-1e-3, kPaper, c), SCurveStatus::kBadDistance);
  EXPECT_EQ(SCurve<double>::plan(std::nan(""), kPaper, c), SCurveStatus::kBadDistance);
  EXPECT_EQ(SCurve<double>::plan(HUGE_VAL, kPaper, c), SCurveStatus::kBadDistance);
  EXPECT_EQ(SCurve<double>::plan(0.1, SCurveLimits<double>{0.0, 50.0, 2500.0}, c),
            SCurveStatus::kBadLimits);
  EXPECT_EQ(SCurve<double>::plan(0.1, SCurveLimits<double>{1.5, -1.0, 2500.0}, c),
            SCurveStatus::kBadLimits);
  EXPECT_EQ(SCurve<double>::plan(0.1, SCurveLimits<double>{1.5, 50.0, HUGE_VAL}, c),
            SCurveStatus::kBadLimits);
  ASSERT_EQ(SCurve<double>::plan(0.0, kPaper, c), SCurveStatus::kOk);
  EXPECT_EQ(c.duration_s(), 0.0);
  EXPECT_EQ(c.sample(0.5).s_m, 0.0);
}

TEST(TrajSCurve, FloatInstantiationMatchesDouble) {
  SCurve<float> cf;
  SCurve<double> cd;
  ASSERT_EQ(SCurve<float>::plan(0.3f, SCurveLimits<float>{1.5f, 50.0f, 2500.0f}, cf),
            SCurveStatus::kOk);
  ASSERT_EQ(SCurve<double>::plan(0.3, kPaper, cd), SCurveStatus::kOk);
  EXPECT_NEAR(cf.duration_s(), cd.duration_s(), 1e-6);
  for (double t = 0.0; t < 0.26; t += 0.01) {
    EXPECT_NEAR(cf.sample(static_cast<float>(t)).s_m, cd.sample(t).s_m, 1e-6);
  }
  ASSERT_EQ(SCurve<float>::plan(1e-6f, SCurveLimits<float>{1.5f, 50.0f, 2500.0f}, cf),
            SCurveStatus::kOk);
  ASSERT_EQ(SCurve<double>::plan(1e-6, kPaper, cd), SCurveStatus::kOk);
  EXPECT_NEAR(cf.duration_s(), cd.duration_s(), 1e-6);
}

}  // namespace

namespace {

TEST(TrajSCurve, FixedPointInstantiationMatchesDouble) {
  // Q31.32 (the M3 variant's scalar): every case of the profile, within a few µm / µs.
  using ffdrive::fixed::Fixed;
  const SCurveLimits<Fixed> lf{Fixed(1.5), Fixed(50.0), Fixed(2500.0)};
  for (double d : {1e-5, 5e-3, 0.05, 0.3, 2.0}) {
    SCurve<Fixed> cf;
    SCurve<double> cd;
    ASSERT_EQ(SCurve<Fixed>::plan(Fixed(d), lf, cf), SCurveStatus::kOk);
    ASSERT_EQ(SCurve<double>::plan(d, kPaper, cd), SCurveStatus::kOk);
    EXPECT_EQ(cf.profile_case(), cd.profile_case()) << d;
    EXPECT_NEAR(cf.duration_s().to_double(), cd.duration_s(), 1e-6) << d;
    for (int k = 0; k <= 50; ++k) {
      const double t = cd.duration_s() * k / 50.0;
      EXPECT_NEAR(cf.sample(Fixed(t)).s_m.to_double(), cd.sample(t).s_m, 2e-6) << d << " " << t;
    }
    EXPECT_EQ(cf.sample(cf.duration_s()).s_m, Fixed(d)) << "exactly on target";
  }
}

}  // namespace
