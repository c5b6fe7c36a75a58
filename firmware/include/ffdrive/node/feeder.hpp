#pragma once
// The producer side of the controller's queue: a planned trajectory (joint points, one per
// tick, stored by the caller: in radians, or already in Q3.28 as a table in flash) pushed in
// Q3.28 as the queue frees up. The feeder keeps a view of the points, never a copy: whoever owns
// them keeps them alive while it feeds.

#include <cstddef>
#include <cstdint>

#include "ffdrive/traj/angle_q28.hpp"
#include "ffdrive/traj/diff_window.hpp"
#include "ffdrive/traj/spsc_ring.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::node {

class QueueFeeder {
 public:
  QueueFeeder() = default;
  QueueFeeder(const JointVec<double>* points_rad, std::size_t count)
      : points_rad_(points_rad), count_(points_rad != nullptr ? count : 0) {}

  void set_points(const JointVec<double>* points_rad, std::size_t count) {
    points_rad_ = points_rad;
    points_q28_ = nullptr;
    count_ = points_rad != nullptr ? count : 0;
    next_ = 0;
    feeding_ = false;
  }
  // Points planned offline and stored in Q3.28 (the product image's compiled-in path): pushed
  // as they are, no conversion in the tick.
  void set_points_q28(const std::int32_t (*points_q28)[kNumJoints], std::size_t count) {
    points_rad_ = nullptr;
    points_q28_ = points_q28;
    count_ = points_q28 != nullptr ? count : 0;
    next_ = 0;
    feeding_ = false;
  }

  // From the first point again (nothing to feed without points).
  void begin() {
    next_ = 0;
    feeding_ = count_ != 0;
  }
  void stop() { feeding_ = false; }

  // As many points as the queue takes now. False when a point is outside the Q3.28 range (it
  // is not pushed, nor is anything after it).
  template <typename Queue>
  bool feed(Queue& queue) {
    while (feeding_ && next_ < count_) {
      traj::QueuedPoint p;
      if (points_q28_ != nullptr) {
        for (std::size_t j = 0; j < kNumJoints; ++j)
          p.q_q28(static_cast<Eigen::Index>(j)) = points_q28_[next_][j];
      } else {
        std::size_t bad = 0;
        if (traj::rad_to_q28(points_rad_[next_], p.q_q28, &bad) != traj::AngleStatus::kOk)
          return false;
      }
      p.last = next_ + 1 == count_;
      if (queue.push(p) != traj::RingStatus::kOk)
        break;
      ++next_;
    }
    return true;
  }

  bool feeding() const { return feeding_; }
  std::size_t next_point() const { return next_; }
  std::size_t count() const { return count_; }

 private:
  const JointVec<double>* points_rad_ = nullptr;
  const std::int32_t (*points_q28_)[kNumJoints] = nullptr;
  std::size_t count_ = 0;
  std::size_t next_ = 0;
  bool feeding_ = false;
};

}  // namespace ffdrive::node
