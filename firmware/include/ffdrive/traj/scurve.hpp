#pragma once
// Jerk-limited ("S-curve", seven-segment) speed profile for a rest-to-rest move of length D
// (paper §4: v_max 1500 mm/s, tangential a_max 50 000 mm/s², jerk/acceleration ratio 50 s⁻¹,
// read as j_max = 50·a_max; see docs/trajectory.md). Time-optimal under the three limits:
//
//   phase:  1      2      3      4      5      6      7
//   jerk:   +j     0      -j     0      -j     0      +j
//   length: t_j    t_a    t_j    t_v    t_j    t_a    t_j
//
// Peak acceleration a_p = j·t_j, peak velocity v_p = a_p·(t_j + t_a); the profile is symmetric,
// D = v_p·(2·t_j + t_a) + v_p·t_v. Four cases, from long to short moves:
//   kFull        v_max and a_max reached: t_j = a/j, t_a = v/a - a/j, t_v = (D - d_acc(v))/v
//   kNoConstAcc  v_max reached, a_max not (v·j < a²): t_j = √(v/j), t_a = 0
//   kNoCruise    a_max reached, v_max not: t_j = a/j, t_a = (√(t_j² + 4D/a) - 3·t_j)/2, t_v = 0
//   kJerkOnly    neither: t_j = ∛(D/(2j)), t_a = t_v = 0
// where d_acc(v) = v·(2·t_j + t_a)/2 is the distance to reach v from rest.
//
// Uses only + - * / and ffdrive::math::sqrt (the cube root is a bounded Newton iteration), so
// the same code could plan on the target.

#include <array>
#include <cstdint>

#include "ffdrive/math.hpp"

namespace ffdrive::traj {

template <typename S>
struct SCurveLimits {
  S v_max_m_s;
  S a_max_m_s2;
  S j_max_m_s3;
};

enum class SCurveStatus : std::uint8_t {
  kOk,
  kBadLimits,    // a limit is not a positive finite number
  kBadDistance,  // distance negative or not finite
};

enum class SCurveCase : std::uint8_t { kZero, kFull, kNoConstAcc, kNoCruise, kJerkOnly };

template <typename S>
struct SCurveSample {
  S s_m;     // distance travelled
  S v_m_s;   // path speed
  S a_m_s2;  // path acceleration
  S j_m_s3;  // path jerk (the phase's constant value)
};

namespace detail {
// ∛y for y > 0 by Newton's method from above: x ← (2x + y/x²)/3 decreases monotonically to ∛y
// from any start above it (AM-GM), so the loop stops when it no longer decreases.
template <typename S>
inline S cbrt_positive(S y) {
  S x = y > S(1) ? y : S(1);
  for (int i = 0; i < 200; ++i) {
    const S next = (S(2) * x + y / (x * x)) / S(3);
    if (!(next < x)) {
      break;
    }
    x = next;
  }
  return x;
}

template <typename S>
inline bool positive_finite(S x) {
  const S zero_if_finite = x - x;
  return x > S(0) && zero_if_finite == zero_if_finite;
}
}  // namespace detail

template <typename S>
class SCurve {
 public:
  static SCurveStatus plan(S distance_m, const SCurveLimits<S>& lim, SCurve& out) {
    if (!detail::positive_finite(lim.v_max_m_s) || !detail::positive_finite(lim.a_max_m_s2) ||
        !detail::positive_finite(lim.j_max_m_s3)) {
      return SCurveStatus::kBadLimits;
    }
    const S zero_if_finite = distance_m - distance_m;
    if (!(distance_m >= S(0)) || !(zero_if_finite == zero_if_finite)) {
      return SCurveStatus::kBadDistance;
    }
    SCurve c;
    c.distance_m_ = distance_m;
    c.jerk_m_s3_ = lim.j_max_m_s3;
    if (distance_m == S(0)) {
      out = c;
      return SCurveStatus::kOk;
    }
    const S v = lim.v_max_m_s, a = lim.a_max_m_s2, j = lim.j_max_m_s3;
    // Acceleration shape that reaches v_max.
    S tj, ta;
    if (v * j >= a * a) {
      tj = a / j;
      ta = v / a - tj;
      c.case_ = SCurveCase::kFull;
    } else {
      tj = math::sqrt(v / j);
      ta = S(0);
      c.case_ = SCurveCase::kNoConstAcc;
    }
    const S d_acc = v * (S(2) * tj + ta) / S(2);
    S tv = S(0);
    if (distance_m >= S(2) * d_acc) {
      tv = (distance_m - S(2) * d_acc) / v;
    } else if (distance_m * j * j >= S(2) * a * a * a) {
      // v_max out of reach, a_max still reached: D = a·(t_j + t_a)·(2·t_j + t_a).
      tj = a / j;
      ta = (math::sqrt(tj * tj + S(4) * distance_m / a) - S(3) * tj) / S(2);
      if (ta < S(0)) {
        ta = S(0);  // rounding at the case boundary only
      }
      c.case_ = SCurveCase::kNoCruise;
    } else {
      // D = 2·j·t_j³, solved in units of a/j (the ratio is ≤ 1 here) so that a fixed-point S
      // never forms the tiny D/(2j) (2e-9 s³ for a 10 µm move).
      const S tau = a / j;
      tj = tau * detail::cbrt_positive(distance_m * j * j / (S(2) * a * a * a));
      ta = S(0);
      c.case_ = SCurveCase::kJerkOnly;
    }
    c.tj_s_ = tj;
    c.ta_s_ = ta;
    c.tv_s_ = tv;
    c.a_peak_m_s2_ = j * tj;
    c.v_peak_m_s_ = c.a_peak_m_s2_ * (tj + ta);
    c.duration_s_ = S(4) * tj + S(2) * ta + tv;
    out = c;
    return SCurveStatus::kOk;
  }

  S distance_m() const { return distance_m_; }
  S duration_s() const { return duration_s_; }
  S v_peak_m_s() const { return v_peak_m_s_; }
  S a_peak_m_s2() const { return a_peak_m_s2_; }
  SCurveCase profile_case() const { return case_; }
  // The seven phase lengths, in order (see the table at the top).
  std::array<S, 7> phase_durations_s() const {
    return {tj_s_, ta_s_, tj_s_, tv_s_, tj_s_, ta_s_, tj_s_};
  }

  // State at time t from the start; t ≤ 0 gives the start, t ≥ duration exactly the target.
  // The second half is evaluated as the mirror of the first (s(t) = D - s_fwd(T - t)), so the
  // end is exact and nothing accumulates along the phases.
  SCurveSample<S> sample(S t_s) const {
    if (!(t_s > S(0))) {
      return {S(0), S(0), S(0), S(0)};
    }
    if (!(t_s < duration_s_)) {
      return {distance_m_, S(0), S(0), S(0)};
    }
    const S half = duration_s_ / S(2);
    if (t_s <= half) {
      return forward(t_s);
    }
    const SCurveSample<S> m = forward(duration_s_ - t_s);
    return {distance_m_ - m.s_m, m.v_m_s, -m.a_m_s2, m.j_m_s3};
  }

 private:
  // First half of the profile, t in [0, duration/2]: phases 1-3 and half of the cruise.
  SCurveSample<S> forward(S t) const {
    const S J = jerk_m_s3_, ap = a_peak_m_s2_, tj = tj_s_, ta = ta_s_;
    const S six = S(6), two = S(2);
    if (t <= tj) {  // phase 1: jerk +J
      return {J * t * t * t / six, J * t * t / two, J * t, J};
    }
    // End of phase 1.
    const S s1 = J * tj * tj * tj / six, v1 = J * tj * tj / two;
    if (t <= tj + ta) {  // phase 2: constant acceleration
      const S u = t - tj;
      return {s1 + v1 * u + ap * u * u / two, v1 + ap * u, ap, S(0)};
    }
    const S s2 = s1 + v1 * ta + ap * ta * ta / two, v2 = v1 + ap * ta;
    if (t <= S(2) * tj + ta) {  // phase 3: jerk -J
      const S u = t - tj - ta;
      return {s2 + v2 * u + ap * u * u / two - J * u * u * u / six, v2 + ap * u - J * u * u / two,
              ap - J * u, -J};
    }
    const S s3 = s2 + v2 * tj + ap * tj * tj / two - J * tj * tj * tj / six;
    const S u = t - S(2) * tj - ta;  // phase 4: cruise at v_peak
    return {s3 + v_peak_m_s_ * u, v_peak_m_s_, S(0), S(0)};
  }

  S distance_m_ = S(0);
  S jerk_m_s3_ = S(0);
  S tj_s_ = S(0), ta_s_ = S(0), tv_s_ = S(0);
  S a_peak_m_s2_ = S(0), v_peak_m_s_ = S(0);
  S duration_s_ = S(0);
  SCurveCase case_ = SCurveCase::kZero;
};

}  // namespace ffdrive::traj
