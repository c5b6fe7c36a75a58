#pragma once
// The reference side of the tick: the queue Q of interpolation points (SPSC ring, producer
// outside the tick), an optional time-scaling stage for controlled stops, and the five-point
// difference window Q_c that yields q*, q̇*, q̈* (paper §3.3).
//
//   producer -> ring -> [checks] -> [stop time-scaler] -> DiffWindow -> (q*, q̇*, q̈*)
//
// Every popped point is checked before it can become a setpoint: inside the joint limits and
// no step larger than the velocity limit times T (docs/reliability.md). A stop ramps the path
// speed r from 1 to 0 over a configured number of ticks: the scaler advances a fractional
// index σ by r each tick and emits the linear interpolation between consecutive points, so
// the window differentiates a decelerating path and the arm stops on the path. Interpolation
// is in integers (Q3.28 × Q16).

#include <cstdint>

#include "ffdrive/control/config.hpp"
#include "ffdrive/traj/angle_q28.hpp"
#include "ffdrive/traj/diff_window.hpp"
#include "ffdrive/traj/spsc_ring.hpp"

namespace ffdrive::control {

enum class RefStatus : std::uint8_t {
  kOk,         // a reference point (or a filling tick holding the first point)
  kLast,       // the last point of the trajectory: the controller then holds it
  kStopped,    // a stop ramp has come to rest: the controller holds this point
  kUnderflow,  // the queue ran dry before the last point
  kInvalid,    // a queued point broke a limit: refused, never used
};

template <typename S>
struct RefSample {
  traj::JointVecQ28 q_q28 = traj::JointVecQ28::Zero();
  JointVec<S> qd_rad_s = JointVec<S>::Zero();
  JointVec<S> qdd_rad_s2 = JointVec<S>::Zero();
  RefStatus status = RefStatus::kOk;
};

template <typename S>
class ReferenceStage {
 public:
  static constexpr std::size_t kQueueCapacity = 256;  // 256 ms of points at 1 kHz
  using Queue = traj::SpscRing<traj::QueuedPoint, kQueueCapacity>;

  ReferenceStage() : window_(kTick_s) {}

  void set_limits(const ReferenceLimits& l) { limits_ = l; }
  Queue& queue() { return queue_; }

  // The first point of the queued trajectory (popped into the stage's own slot, not lost).
  bool peek_first(traj::JointVecQ28& q) {
    if (!has_pending_) {
      if (queue_.pop(pending_) != traj::RingStatus::kOk)
        return false;
      has_pending_ = true;
    }
    q = pending_.q_q28;
    return true;
  }

  void start() {
    window_.reset();
    stopping_ = false;
    have_prev_ = false;
  }

  void begin_stop(std::uint32_t ramp_ticks) {
    stopping_ = true;
    ramp_ticks_ = ramp_ticks == 0u ? 1u : ramp_ticks;
    ramp_tick_ = 0;
    phase_q16_ = 0;
    have_b_ = false;
    scaler_done_ = false;
    a_ = prev_;  // the newest point the window has taken in
    if (!have_prev_) {
      // Stopped before the first tick: the first point alone becomes the whole trajectory.
      RefStatus bad = RefStatus::kOk;
      if (pop_checked(a_, bad)) {
        a_.last = true;
      } else {
        scaler_done_ = true;
      }
    }
  }

  // Drops the rest of the trajectory (after a stop, a disable or a fault).
  void flush() {
    traj::QueuedPoint p;
    while (queue_.pop(p) == traj::RingStatus::kOk) {
    }
    has_pending_ = false;
    stopping_ = false;
    window_.reset();
    have_prev_ = false;
  }

  RefSample<S> next() {
    RefSample<S> r;
    traj::DiffOutput<S> out;
    traj::WindowStatus ws;
    if (!window_.wants_input()) {
      ws = window_.step(nullptr, out);  // draining the last two points
    } else {
      traj::QueuedPoint p;
      bool got = false;
      RefStatus bad = RefStatus::kOk;
      if (stopping_) {
        got = scale_next(p, bad);
      } else {
        got = pop_checked(p, bad);
      }
      if (bad != RefStatus::kOk) {
        r.status = bad;
        fill(r, last_out_);
        return r;
      }
      ws = window_.step(got ? &p : nullptr, out);
    }
    switch (ws) {
      case traj::WindowStatus::kOk:
      case traj::WindowStatus::kFilling:
        last_out_ = out;
        fill(r, out);
        if (!window_.active())
          r.status = stopping_ ? RefStatus::kStopped : RefStatus::kLast;
        return r;
      case traj::WindowStatus::kStarved:
      case traj::WindowStatus::kIdle:
      case traj::WindowStatus::kInputWhileDraining:
        fill(r, last_out_);
        r.qd_rad_s.setZero();
        r.qdd_rad_s2.setZero();
        r.status = RefStatus::kUnderflow;
        return r;
    }
    r.status = RefStatus::kUnderflow;
    return r;
  }

 private:
  static void fill(RefSample<S>& r, const traj::DiffOutput<S>& o) {
    r.q_q28 = o.q_q28;
    r.qd_rad_s = o.qd_rad_s;
    r.qdd_rad_s2 = o.qdd_rad_s2;
  }

  // Pops the next point and checks it; the checked point becomes `prev_`.
  bool pop_checked(traj::QueuedPoint& p, RefStatus& bad) {
    if (has_pending_) {
      p = pending_;
      has_pending_ = false;
    } else if (queue_.pop(p) != traj::RingStatus::kOk) {
      return false;
    }
    for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(kNumJoints); ++j) {
      const std::int64_t q = p.q_q28(j);
      bool ok = q >= limits_.q_min_q28(j) && q <= limits_.q_max_q28(j);
      if (have_prev_) {
        const std::int64_t step = q - static_cast<std::int64_t>(prev_.q_q28(j));
        ok = ok && step <= limits_.max_step_q28(j) && -step <= limits_.max_step_q28(j);
      }
      if (!ok) {
        bad = RefStatus::kInvalid;
        return false;
      }
    }
    prev_ = p;
    have_prev_ = true;
    return true;
  }

  // One tick of the stop ramp: advance σ by r and emit the interpolated point.
  bool scale_next(traj::QueuedPoint& p, RefStatus& bad) {
    if (scaler_done_)
      return false;
    ++ramp_tick_;
    const std::uint32_t r_q16 =
        ramp_tick_ >= ramp_ticks_
            ? 0u
            : static_cast<std::uint32_t>((std::uint64_t{ramp_ticks_ - ramp_tick_} << 16) /
                                         ramp_ticks_);
    phase_q16_ += r_q16;
    while (phase_q16_ >= (1u << 16) && !a_.last) {
      if (!have_b_) {
        if (!pop_checked(b_, bad)) {
          if (bad != RefStatus::kOk)
            return false;
          break;  // queue dry: keep interpolating toward what we have (holds at a_)
        }
        have_b_ = true;
      }
      a_ = b_;
      have_b_ = false;
      phase_q16_ -= (1u << 16);
    }
    if (!have_b_ && !a_.last && phase_q16_ > 0u) {
      if (pop_checked(b_, bad)) {
        have_b_ = true;
      } else if (bad != RefStatus::kOk) {
        return false;
      }
    }
    p = a_;
    if (have_b_ && !a_.last) {
      for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(kNumJoints); ++j) {
        const std::int64_t d = static_cast<std::int64_t>(b_.q_q28(j)) - a_.q_q28(j);
        p.q_q28(j) = static_cast<traj::angle_q28>(a_.q_q28(j) + ((d * phase_q16_) >> 16));
      }
    }
    p.last = a_.last || r_q16 == 0u;
    if (p.last)
      scaler_done_ = true;
    return true;
  }

  Queue queue_;
  traj::DiffWindow<S> window_;
  ReferenceLimits limits_;
  traj::QueuedPoint pending_;
  bool has_pending_ = false;
  traj::QueuedPoint prev_;
  bool have_prev_ = false;
  traj::DiffOutput<S> last_out_{};
  // Stop ramp.
  bool stopping_ = false;
  bool scaler_done_ = false;
  std::uint32_t ramp_ticks_ = 1;
  std::uint32_t ramp_tick_ = 0;
  std::uint32_t phase_q16_ = 0;
  traj::QueuedPoint a_, b_;
  bool have_b_ = false;
};

}  // namespace ffdrive::control
