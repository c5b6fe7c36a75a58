#pragma once
// The five-point difference window Q_c (paper §3.3, docs/trajectory.md): turns the joint queue
// Q of interpolation points q* into q̇*, q̈* by central differences, one point per 1 ms tick.
//
// Timing (the 2-tick lookahead): the window's output at trajectory tick k is point k - 2 of
// the queue. The central difference of point j needs q_{j+1} and q_{j+2}, so the newest point
// queued is always two ticks ahead of the point whose derivatives are known; the controller
// tracks the point it outputs (q*, q̇*, q̈* of the same point), not the newest one. A trajectory
// of N points therefore occupies N + 2 ticks: two filling ticks (output: hold the first point,
// zero derivatives, status kFilling), N output ticks, then idle (hold the last point).
//
// Rules per output point j of a trajectory of N points (0-based; paper 1-based):
//   j = 0 and j = N-1 (first, last):   q̇ = q̈ = 0                      (paper §3.3)
//   j = 1 and j = N-2 (second, second-to-last): three-point           (eq. 28-31)
//   otherwise: five-point central                                     (eq. 26-27)
// The producer marks the last point (QueuedPoint::last) so the window knows N and drains the
// final two points without new input.
//
// Angles arrive as Q3.28 integers; the sums are taken in int64 (exact: |sum| < 2^37) and
// scaled to S only at the end, so the rounding noise that would otherwise be amplified by
// ~√6/T² in q̈ (≈0.17 rad/s² in float32 near 3 rad) does not exist.

#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "ffdrive/traj/angle_q28.hpp"
#include "ffdrive/traj/spsc_ring.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::traj {

// One element of the joint queue Q as handed from the producer to the tick.
struct QueuedPoint {
  JointVecQ28 q_q28 = JointVecQ28::Zero();
  bool last = false;  // the final point of this trajectory: apply the end rules after it
};

using JointVecI64 = Eigen::Matrix<std::int64_t, static_cast<int>(kNumJoints), 1>;

enum class DiffRule : std::uint8_t {
  kFirst,         // q̇ = q̈ = 0
  kSecond,        // eq. 28-29
  kCentral,       // eq. 26-27
  kSecondToLast,  // eq. 30-31
  kLast,          // q̇ = q̈ = 0
  kHold,          // not a trajectory point: holding the first (filling) or last (idle) point
};

enum class WindowStatus : std::uint8_t {
  kOk,       // out holds point `index` of the current trajectory
  kFilling,  // first two ticks of a trajectory: out holds the first point, zero derivatives
  kIdle,     // no trajectory in progress: out holds the last point, zero derivatives
  kStarved,  // mid-trajectory and no point arrived: out repeats the previous output; the
             // trajectory clock does not advance (the caller decides hold or fault)
  kInputWhileDraining,  // a point was offered while the last two points drain: refused, the
                        // caller must not pop during draining (use tick(), or wants_input())
};

template <typename S>
struct DiffOutput {
  JointVecQ28 q_q28 = JointVecQ28::Zero();
  JointVec<S> q_rad = JointVec<S>::Zero();
  JointVec<S> qd_rad_s = JointVec<S>::Zero();
  JointVec<S> qdd_rad_s2 = JointVec<S>::Zero();
  DiffRule rule = DiffRule::kHold;
  std::uint32_t index = 0;  // point index j within the trajectory (valid with kOk)
};

// Integer numerators of the differences, before scaling: q̇ = d1 / (den1·T), q̈ = d2 / (den2·T²).
struct DiffSums {
  JointVecI64 d1 = JointVecI64::Zero();
  JointVecI64 d2 = JointVecI64::Zero();
};

// eq. 26-27: d1 = q₋₂ − 8q₋₁ + 8q₊₁ − q₊₂ (÷12T), d2 = −q₊₂ + 16q₊₁ − 30q₀ + 16q₋₁ − q₋₂ (÷12T²).
inline DiffSums five_point_sums(const JointVecQ28& qm2, const JointVecQ28& qm1,
                                const JointVecQ28& q0, const JointVecQ28& qp1,
                                const JointVecQ28& qp2) {
  DiffSums s;
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(kNumJoints); ++i) {
    const std::int64_t a = qm2(i), b = qm1(i), c = q0(i), d = qp1(i), e = qp2(i);
    s.d1(i) = a - 8 * b + 8 * d - e;
    s.d2(i) = -e + 16 * d - 30 * c + 16 * b - a;
  }
  return s;
}

// eq. 28-31: d1 = q₊₁ − q₋₁ (÷2T), d2 = q₊₁ − 2q₀ + q₋₁ (÷T²).
inline DiffSums three_point_sums(const JointVecQ28& qm1, const JointVecQ28& q0,
                                 const JointVecQ28& qp1) {
  DiffSums s;
  for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(kNumJoints); ++i) {
    const std::int64_t b = qm1(i), c = q0(i), d = qp1(i);
    s.d1(i) = d - b;
    s.d2(i) = d - 2 * c + b;
  }
  return s;
}

template <typename S>
class DiffWindow {
 public:
  static constexpr std::uint32_t kLookahead_ticks = 2;  // output point = newest point - 2

  // 1/T² as (1/T)/T, never 1/(T·T): T² = 1e-6 is only 4295 LSB in Q31.32 (7e-6 relative
  // error), 1/T keeps full precision in every scalar. Q15.16 takes them from double
  // (Q28Rate: neither T nor 1/(12 T²) fits its format).
  explicit DiffWindow(double period_s)
      : inv_12T_(rate(period_s, 12.0, false)),
        inv_12T2_(rate(period_s, 12.0, true)),
        inv_2T_(rate(period_s, 2.0, false)),
        inv_T2_(rate(period_s, 1.0, true)) {}

  // Forget any trajectory in progress; the held point is kept.
  void reset() {
    active_ = false;
    last_received_ = false;
    received_ = 0;
    ticks_ = 0;
    next_out_ = 0;
  }

  // False while the final two points drain: the tick must not pop the ring then, or the next
  // trajectory's first point would be consumed into this one.
  bool wants_input() const { return !(active_ && last_received_); }
  bool active() const { return active_; }

  // One tick with the point popped this tick (nullptr when none was available).
  WindowStatus step(const QueuedPoint* in, DiffOutput<S>& out) {
    if (in != nullptr && !wants_input()) {
      out = out_;
      return WindowStatus::kInputWhileDraining;
    }
    if (!active_) {
      if (in == nullptr) {
        out_.rule = DiffRule::kHold;
        out = out_;
        return WindowStatus::kIdle;
      }
      active_ = true;
      last_received_ = false;
      received_ = 0;
      ticks_ = 0;
      next_out_ = 0;
    } else if (in == nullptr && !last_received_) {
      out = out_;
      return WindowStatus::kStarved;
    } else {
      ++ticks_;  // a trajectory tick: one more point in, or one drain step
    }
    if (in != nullptr) {
      hist_[received_ % kWindow] = in->q_q28;
      ++received_;
      last_received_ = in->last;
    }
    if (ticks_ < next_out_ + kLookahead_ticks) {
      hold(hist_[0]);  // received_ == 1 or 2 here: the first point is in slot 0
      out = out_;
      return WindowStatus::kFilling;
    }
    emit(next_out_);
    ++next_out_;
    if (last_received_ && next_out_ >= received_) {
      active_ = false;  // last point emitted: hold it from now on
    }
    out = out_;
    return WindowStatus::kOk;
  }

  // Convenience for the tick: pops from the ring only when the window wants input.
  template <std::size_t N>
  WindowStatus tick(SpscRing<QueuedPoint, N>& ring, DiffOutput<S>& out) {
    QueuedPoint p;
    if (wants_input() && ring.pop(p) == RingStatus::kOk) {
      return step(&p, out);
    }
    return step(nullptr, out);
  }

 private:
  static constexpr std::uint32_t kWindow = 5;

  // 1 / (den T) or 1 / (den T²), in S arithmetic where S holds the constants.
  static Q28Rate<S> rate(double period_s, double den, bool squared) {
    if constexpr (std::is_same_v<S, fixed::Q16>) {
      return Q28Rate<S>(squared ? 1.0 / (den * period_s) / period_s : 1.0 / (den * period_s));
    } else {
      const S t = S(period_s);
      S k = den == 1.0 ? S(1) / t : S(1) / (S(den) * t);
      if (squared)
        k = k / t;
      return Q28Rate<S>(k);
    }
  }

  const JointVecQ28& at(std::uint32_t j) const { return hist_[j % kWindow]; }

  void hold(const JointVecQ28& q) {
    out_.q_q28 = q;
    out_.q_rad = q28_to_rad<S>(q);
    out_.qd_rad_s.setZero();
    out_.qdd_rad_s2.setZero();
    out_.rule = DiffRule::kHold;
  }

  void emit(std::uint32_t j) {
    // N is known once the last point is in; before that, j + 2 < N is guaranteed.
    const bool is_last = last_received_ && j + 1 == received_;
    const bool is_second_to_last = last_received_ && j + 2 == received_;
    const JointVecQ28& q = at(j);
    out_.q_q28 = q;
    out_.q_rad = q28_to_rad<S>(q);
    out_.index = j;
    if (j == 0 || is_last) {
      out_.qd_rad_s.setZero();
      out_.qdd_rad_s2.setZero();
      out_.rule = j == 0 ? DiffRule::kFirst : DiffRule::kLast;
      return;
    }
    if (j == 1 || is_second_to_last) {
      scale(three_point_sums(at(j - 1), q, at(j + 1)), inv_2T_, inv_T2_);
      out_.rule = j == 1 ? DiffRule::kSecond : DiffRule::kSecondToLast;
      return;
    }
    scale(five_point_sums(at(j - 2), at(j - 1), q, at(j + 1), at(j + 2)), inv_12T_, inv_12T2_);
    out_.rule = DiffRule::kCentral;
  }

  void scale(const DiffSums& s, const Q28Rate<S>& k1, const Q28Rate<S>& k2) {
    for (Eigen::Index i = 0; i < static_cast<Eigen::Index>(kNumJoints); ++i) {
      out_.qd_rad_s(i) = k1(s.d1(i));
      out_.qdd_rad_s2(i) = k2(s.d2(i));
    }
  }

  Q28Rate<S> inv_12T_, inv_12T2_, inv_2T_, inv_T2_;
  JointVecQ28 hist_[kWindow] = {JointVecQ28::Zero(), JointVecQ28::Zero(), JointVecQ28::Zero(),
                                JointVecQ28::Zero(), JointVecQ28::Zero()};
  DiffOutput<S> out_{};
  bool active_ = false;
  bool last_received_ = false;
  std::uint32_t received_ = 0;  // points of this trajectory taken in
  std::uint32_t ticks_ = 0;     // trajectory ticks since the first point (0 at its arrival)
  std::uint32_t next_out_ = 0;  // index of the next point to output
};

}  // namespace ffdrive::traj
