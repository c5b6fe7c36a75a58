#pragma once
// Motor-side encoder counts -> joint angle in Q3.28 (1 rad = 2^28), all in integers so that
// position errors and velocity differences are exact (docs/fixed-point.md, "Formats, per
// quantity").
//
// The drive latches a wrapping uint32 counter. At boot the counter is read as the signed
// absolute position (multi-turn absolute encoder, zero at the joint's zero); from then on the
// position advances by the signed difference of consecutive readings, so a counter wrap is
// continuous (unsigned subtraction, no signed overflow).

#include <algorithm>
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
    fresh_raw_ = raw;
    position_counts_ = static_cast<std::int32_t>(raw);  // two's complement: absolute at boot
    fresh_position_ = position_counts_;
    last_step_ = 0;
    initialised_ = true;
  }
  // Counts moved since the last accepted reading, modulo 2^32 (no signed overflow at a wrap).
  std::int32_t step_to(std::uint32_t raw) const {
    return static_cast<std::int32_t>(raw - fresh_raw_);
  }
  // Accepts a reading `ticks` ticks after the last accepted one (1 normally, more after coasted
  // ticks): the position becomes exact again and the speed is the mean over those ticks.
  void update(std::uint32_t raw, std::uint32_t ticks) {
    const std::int32_t total = step_to(raw);
    fresh_raw_ = raw;
    fresh_position_ += total;
    position_counts_ = fresh_position_;
    last_step_ = ticks <= 1u ? total : total / static_cast<std::int32_t>(ticks);
  }
  // Accepts a reading after a gap longer than the watchdog: the position becomes exact again,
  // but the speed is unknown (the mean over the gap says nothing of the speed now: a drive's
  // quick stop may have stopped the joint meanwhile), so it is zero until the next reading.
  void rereference(std::uint32_t raw) {
    update(raw, 1u);
    last_step_ = 0;
  }
  // No (trusted) reading this tick: advance one tick at the last speed, so a glitch or a lost
  // frame leaves no spike in the position nor in its differences.
  void coast() { position_counts_ += last_step_; }
  std::int32_t last_step() const { return last_step_; }
  bool initialised() const { return initialised_; }
  std::int64_t position_counts() const { return position_counts_; }

  // Joint angle in Q3.28 (exact to the calibration's rounding; ±8 rad range).
  std::int64_t angle_q28(const EncoderCalibration& c) const {
    // rel·scale must stay inside int64 (scale < 2^30): 2^33 counts are hundreds of joint turns,
    // far beyond any joint's range, so an estimate run beyond them (readings with no plausible
    // step to judge them by, e.g. after gaps) reads as a position beyond the limits
    // (kPositionLimit latches), never as an overflow.
    constexpr std::int64_t kMaxRel = (std::int64_t{1} << 33) - 1;
    const std::int64_t rel = std::clamp<std::int64_t>(
        (position_counts_ - c.zero_counts) * c.direction, -kMaxRel, kMaxRel);
    // Arithmetic shift of a possibly negative product: round toward −inf, same for all joints.
    return (rel * c.scale) >> c.shift;
  }

 private:
  std::uint32_t fresh_raw_ = 0;       // the last accepted reading
  std::int64_t fresh_position_ = 0;   // the position it gave
  std::int64_t position_counts_ = 0;  // now (coasted past fresh_position_ when needed)
  std::int32_t last_step_ = 0;        // counts per tick
  bool initialised_ = false;
};

}  // namespace ffdrive::control
