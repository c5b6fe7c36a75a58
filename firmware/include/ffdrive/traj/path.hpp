#pragma once
// Straight-line Cartesian moves between taught points, sampled every tick (paper §4): the
// tool point travels on the segment with the S-curve speed profile (scurve.hpp) and the
// orientation turns by slerp with the same path parameter u = s/L ∈ [0, 1], so position and
// orientation start, stop and arrive together. Each move starts and ends at rest ("stop at each
// point"). Fixed capacity for the number of moves, no heap: the target could plan on board.
//
// Sampling: move i is sampled at local ticks n = 1..N_i, t = min(n·T, duration_i),
// N_i = ceil(duration_i / T), so the last tick of every move lands exactly on its taught point
// and the next move starts from there (its n = 0 is that same point and is not repeated). The
// whole path begins with the start point (tick 0). The last interval of a move is shorter than
// T by less than one tick; the tool is then within j·T³/6 (0.4 µm at the paper's jerk) of rest.

#include <array>
#include <cstddef>
#include <cstdint>

#include "ffdrive/math.hpp"
#include "ffdrive/traj/scurve.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::traj {

// Unit quaternion (w, x, y, z).
template <typename S>
using Quat = Eigen::Matrix<S, 4, 1>;

// Rotation matrix -> unit quaternion (Shepperd's method: divide by the largest of the four
// candidate components, so it is well conditioned for every rotation).
template <typename S>
inline Quat<S> quat_from_rotation(const Mat3<S>& R) {
  const S tr = R(0, 0) + R(1, 1) + R(2, 2);
  const S quarter = S(0.25), one = S(1), two = S(2);
  Quat<S> q;
  if (tr >= R(0, 0) && tr >= R(1, 1) && tr >= R(2, 2)) {
    const S r = math::sqrt(one + tr) * two;  // 4w
    q << quarter * r, (R(2, 1) - R(1, 2)) / r, (R(0, 2) - R(2, 0)) / r, (R(1, 0) - R(0, 1)) / r;
  } else if (R(0, 0) >= R(1, 1) && R(0, 0) >= R(2, 2)) {
    const S r = math::sqrt(one + R(0, 0) - R(1, 1) - R(2, 2)) * two;  // 4x
    q << (R(2, 1) - R(1, 2)) / r, quarter * r, (R(0, 1) + R(1, 0)) / r, (R(0, 2) + R(2, 0)) / r;
  } else if (R(1, 1) >= R(2, 2)) {
    const S r = math::sqrt(one + R(1, 1) - R(0, 0) - R(2, 2)) * two;  // 4y
    q << (R(0, 2) - R(2, 0)) / r, (R(0, 1) + R(1, 0)) / r, quarter * r, (R(1, 2) + R(2, 1)) / r;
  } else {
    const S r = math::sqrt(one + R(2, 2) - R(0, 0) - R(1, 1)) * two;  // 4z
    q << (R(1, 0) - R(0, 1)) / r, (R(0, 2) + R(2, 0)) / r, (R(1, 2) + R(2, 1)) / r, quarter * r;
  }
  return q / math::sqrt(q.squaredNorm());
}

template <typename S>
inline Mat3<S> rotation_from_quat(const Quat<S>& q) {
  const S w = q(0), x = q(1), y = q(2), z = q(3), one = S(1), two = S(2);
  Mat3<S> R;
  R << one - two * (y * y + z * z), two * (x * y - w * z), two * (x * z + w * y),  //
      two * (x * y + w * z), one - two * (x * x + z * z), two * (y * z - w * x),   //
      two * (x * z - w * y), two * (y * z + w * x), one - two * (x * x + y * y);
  return R;
}

// A taught pose in SI: tool point position and orientation.
template <typename S>
struct CartesianPoint {
  Vec3<S> p_m = Vec3<S>::Zero();
  Quat<S> q_wxyz = Quat<S>(S(1), S(0), S(0), S(0));
};

template <typename S>
struct MoveLimits {
  SCurveLimits<S> path;  // tangential limits on the tool point (or on the equivalent length)
  // Rotation is planned on an equivalent length angle·radius, so the move's profile runs on
  // max(|Δp|, angle·radius): a point `radius` away from the tool centre then never moves faster
  // than the path limits, and pure reorientations get a well-defined profile.
  S rotation_radius_m;
};

enum class MoveStatus : std::uint8_t {
  kOk,
  kDegenerate,  // start and end coincide in position and orientation
  kBadLimits,   // the S-curve refused the limits
};

template <typename S>
struct MoveSample {
  Vec3<S> p_m;
  Quat<S> q_wxyz;
  S u;  // path parameter in [0, 1]
  SCurveSample<S> profile;
};

template <typename S>
class LinearMove {
 public:
  static MoveStatus plan(const CartesianPoint<S>& from, const CartesianPoint<S>& to,
                         const MoveLimits<S>& lim, LinearMove& out) {
    LinearMove m;
    m.p0_ = from.p_m;
    m.p1_ = to.p_m;  // kept as given: p0 + (p1 - p0) need not round back to p1
    m.dp_ = to.p_m - from.p_m;
    m.q0_ = from.q_wxyz;
    m.q1_ = to.q_wxyz;
    S c = m.q0_.dot(m.q1_);
    if (c < S(0)) {  // q and -q are the same rotation: take the short way round
      m.q1_ = -m.q1_;
      c = -c;
    }
    if (c > S(1)) {
      c = S(1);
    }
    const S sin_half = math::sqrt(S(1) - c * c);
    m.half_angle_rad_ = math::atan2(sin_half, c);
    m.inv_sin_half_ = sin_half > S(0) ? S(1) / sin_half : S(0);
    m.length_m_ = math::sqrt(m.dp_.squaredNorm());
    const S rot_length_m = S(2) * m.half_angle_rad_ * lim.rotation_radius_m;
    m.plan_length_m_ = m.length_m_ > rot_length_m ? m.length_m_ : rot_length_m;
    if (!(m.plan_length_m_ > S(0))) {
      return MoveStatus::kDegenerate;
    }
    if (SCurve<S>::plan(m.plan_length_m_, lim.path, m.profile_) != SCurveStatus::kOk) {
      return MoveStatus::kBadLimits;
    }
    out = m;
    return MoveStatus::kOk;
  }

  S duration_s() const { return profile_.duration_s(); }
  S length_m() const { return length_m_; }
  S rotation_angle_rad() const { return S(2) * half_angle_rad_; }
  const SCurve<S>& profile() const { return profile_; }
  Vec3<S> start_m() const { return p0_; }
  Vec3<S> end_m() const { return p1_; }

  MoveSample<S> sample(S t_s) const {
    MoveSample<S> r;
    r.profile = profile_.sample(t_s);
    const bool at_end = !(t_s < profile_.duration_s());
    r.u = at_end ? S(1) : r.profile.s_m / plan_length_m_;
    r.p_m = at_end ? p1_ : Vec3<S>(p0_ + dp_ * r.u);
    r.q_wxyz = slerp(r.u);
    return r;
  }

 private:
  Quat<S> slerp(S u) const {
    // Below ~1e-6 rad sin(uθ)/sin θ → u: the linear blend is then exact to rounding.
    if (!(half_angle_rad_ > S(1e-6))) {
      const Quat<S> q = q0_ * (S(1) - u) + q1_ * u;
      return q / math::sqrt(q.squaredNorm());
    }
    const S w0 = math::sin((S(1) - u) * half_angle_rad_) * inv_sin_half_;
    const S w1 = math::sin(u * half_angle_rad_) * inv_sin_half_;
    return q0_ * w0 + q1_ * w1;
  }

  Vec3<S> p0_ = Vec3<S>::Zero(), p1_ = Vec3<S>::Zero(), dp_ = Vec3<S>::Zero();
  Quat<S> q0_ = Quat<S>(S(1), S(0), S(0), S(0)), q1_ = Quat<S>(S(1), S(0), S(0), S(0));
  S half_angle_rad_ = S(0), inv_sin_half_ = S(0);
  S length_m_ = S(0), plan_length_m_ = S(0);
  SCurve<S> profile_{};
};

enum class PathStatus : std::uint8_t {
  kOk,
  kFull,        // more moves than the plan's fixed capacity
  kDegenerate,  // a move from a point to the same point
  kBadLimits,
  kTooLong,  // more ticks than the 32-bit tick counter holds
};

// One tick of the path.
template <typename S>
struct PathSample {
  Vec3<S> p_m;
  Quat<S> q_wxyz;
  S path_speed_m_s;
  std::uint32_t tick;        // global tick index from the path start
  std::uint16_t move_index;  // move the sample belongs to (0 for the start point)
  bool last;                 // final tick of the whole path
};

template <typename S, std::size_t kMaxMoves>
class PathPlan {
 public:
  static constexpr std::size_t kCapacity = kMaxMoves;

  explicit PathPlan(S period_s) : period_s_(period_s) {}

  void clear() { count_ = 0; }

  // Appends the move from `from` to `to` (the caller passes the previous move's end as `from`).
  PathStatus add(const CartesianPoint<S>& from, const CartesianPoint<S>& to,
                 const MoveLimits<S>& lim) {
    if (count_ >= kMaxMoves) {
      return PathStatus::kFull;
    }
    LinearMove<S> m;
    switch (LinearMove<S>::plan(from, to, lim, m)) {
      case MoveStatus::kOk:
        break;
      case MoveStatus::kDegenerate:
        return PathStatus::kDegenerate;
      case MoveStatus::kBadLimits:
        return PathStatus::kBadLimits;
    }
    // N = ceil(duration / T), counted without a float-to-int conversion of a huge value.
    const S limit_ticks = S(2147483647.0);
    const S ticks_s = m.duration_s() / period_s_;
    if (!(ticks_s < limit_ticks)) {
      return PathStatus::kTooLong;
    }
    std::uint32_t n = static_cast<std::uint32_t>(static_cast<std::int32_t>(ticks_s));
    while (S(static_cast<std::int32_t>(n)) * period_s_ < m.duration_s()) {
      ++n;
    }
    const std::uint32_t before = count_ == 0 ? 1u : first_tick_[count_ - 1] + ticks_[count_ - 1];
    if (n > 0x7fffffffu - before) {
      return PathStatus::kTooLong;
    }
    moves_[count_] = m;
    ticks_[count_] = n;
    first_tick_[count_] = before;
    ++count_;
    return PathStatus::kOk;
  }

  std::size_t size() const { return count_; }
  S period_s() const { return period_s_; }
  const LinearMove<S>& move(std::size_t i) const { return moves_[i]; }
  std::uint32_t move_ticks(std::size_t i) const { return ticks_[i]; }
  // Global tick index of move i's first sample (its n = 1).
  std::uint32_t move_first_tick(std::size_t i) const { return first_tick_[i]; }
  // Samples in the whole path: the start point plus every move's ticks.
  std::uint32_t total_ticks() const {
    return count_ == 0 ? 0u : first_tick_[count_ - 1] + ticks_[count_ - 1];
  }
  S duration_s() const {
    S d = S(0);
    for (std::size_t i = 0; i < count_; ++i) {
      d = d + moves_[i].duration_s();
    }
    return d;
  }

 private:
  S period_s_;
  std::array<LinearMove<S>, kMaxMoves> moves_{};
  std::array<std::uint32_t, kMaxMoves> ticks_{};
  std::array<std::uint32_t, kMaxMoves> first_tick_{};
  std::size_t count_ = 0;
};

// Walks a PathPlan one tick at a time (bounded work per call: one profile evaluation and one
// slerp), so it can run in the producer at the tick rate.
template <typename S, std::size_t kMaxMoves>
class PathCursor {
 public:
  explicit PathCursor(const PathPlan<S, kMaxMoves>& plan) : plan_(plan) {}

  void rewind() {
    move_ = 0;
    n_ = 0;
    tick_ = 0;
    done_ = false;
  }

  // Writes the next sample; false once the path is exhausted (or empty).
  bool next(PathSample<S>& out) {
    if (done_ || plan_.size() == 0) {
      return false;
    }
    const LinearMove<S>& m = plan_.move(move_);
    S t_s = S(static_cast<std::int32_t>(n_)) * plan_.period_s();
    if (t_s > m.duration_s()) {
      t_s = m.duration_s();  // last tick of the move: exactly on the taught point
    }
    const MoveSample<S> ms = m.sample(t_s);
    out.p_m = ms.p_m;
    out.q_wxyz = ms.q_wxyz;
    out.path_speed_m_s = ms.profile.v_m_s;
    out.tick = tick_;
    out.move_index = static_cast<std::uint16_t>(move_);
    out.last = move_ + 1 == plan_.size() && n_ == plan_.move_ticks(move_);
    // Advance: after a move's last tick, continue with the next move's n = 1.
    ++tick_;
    if (n_ >= plan_.move_ticks(move_)) {
      if (move_ + 1 >= plan_.size()) {
        done_ = true;
      } else {
        ++move_;
        n_ = 1;
      }
    } else {
      ++n_;
    }
    return true;
  }

 private:
  const PathPlan<S, kMaxMoves>& plan_;
  std::size_t move_ = 0;
  std::uint32_t n_ = 0;
  std::uint32_t tick_ = 0;
  bool done_ = false;
};

}  // namespace ffdrive::traj
