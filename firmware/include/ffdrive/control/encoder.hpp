#pragma once
// Motor-side encoder counts -> joint angle in Q3.28 (1 rad = 2^28), all in integers so that
// position errors and velocity differences are exact (spec §2).
//
// The drive latches a wrapping uint32 counter. At boot the counter is read as the signed
// absolute position (multi-turn absolute encoder, zero at the joint's zero); from then on the
// position advances by the signed difference of consecutive readings, so a counter wrap is
// continuous (unsigned subtraction, no signed overflow).

#include <cstdint>

#include "ffdrive/traj/angle_q28.hpp"

namespace ffdrive::control {

struct EncoderCalibration {
  std::int64_t zero_counts = 0;  // motor counts at joint angle 0
  // Q3.28 units per count as (scale >> shift): scale < 2^30 keeps counts·scale inside int64.
  std::int64_t scale = 0;
  int shift = 0;
  std::int32_t direction = 1;  // +1 or −1 (motor vs joint sense)
};

// counts_per_joint_rev = encoder counts per motor revolution × gear ratio.
inline EncoderCalibration make_encoder_calibration(double counts_per_joint_rev,
                                                   std::int64_t zero_counts, std::int32_t dir) {
  EncoderCalibration c;
  c.zero_counts = zero_counts;
  c.direction = dir < 0 ? -1 : 1;
  const double q28_per_count =
      6.283185307179586 * static_cast<double>(traj::kQ28One) / counts_per_joint_rev;
  int shift = 0;
  double scaled = q28_per_count;
  while (scaled * 2.0 < 1073741824.0 && shift < 62) {  // largest shift with scale < 2^30
    scaled *= 2.0;
    ++shift;
  }
  c.scale = static_cast<std::int64_t>(scaled + 0.5);
  c.shift = shift;
  return c;
}

class JointEncoder {
 public:
  void init(std::uint32_t raw) {
    last_raw_ = raw;
    position_counts_ = static_cast<std::int32_t>(raw);  // two's complement: absolute at boot
    initialised_ = true;
  }
  // Advances by the wrapped difference; returns the step in counts (for plausibility checks).
  std::int32_t update(std::uint32_t raw) {
    const auto step = static_cast<std::int32_t>(raw - last_raw_);  // modulo 2^32
    last_raw_ = raw;
    position_counts_ += step;
    return step;
  }
  bool initialised() const { return initialised_; }
  std::int64_t position_counts() const { return position_counts_; }

  // Joint angle in Q3.28 (exact to the calibration's rounding; ±8 rad range).
  std::int64_t angle_q28(const EncoderCalibration& c) const {
    const std::int64_t rel = (position_counts_ - c.zero_counts) * c.direction;
    // Arithmetic shift of a possibly negative product: round toward −inf, same for all joints.
    return (rel * c.scale) >> c.shift;
  }

 private:
  std::uint32_t last_raw_ = 0;
  std::int64_t position_counts_ = 0;
  bool initialised_ = false;
};

}  // namespace ffdrive::control
