#pragma once
// The golden-vector scenario, shared by the host generator (tests/target/golden_gen.cpp, which
// records it against a plant) and the target image (firmware/target/replay_main.cpp, which
// replays the recorded encoder counts from flash): one definition of what a tick does, so the
// two can only differ by the scalar arithmetic of the machine they run on.
//
// A tick of the scenario: apply the tick's command (enable, set method, load a lap of the gate
// path into the producer, start), let the producer top up the controller's queue, then run
// the controller tick on the encoder counts. Core headers only: no HAL, no heap.

#include <bit>
#include <cstdint>
#include <cstring>
#include <type_traits>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/fixed/fixed.hpp"
#include "ffdrive/fixed/q16.hpp"
#include "ffdrive/node/control_core.hpp"
#include "ffdrive/robot/rnea.hpp"

namespace ffdrive::replay {

enum class Command : std::uint8_t {
  kNone = 0,
  kEnable,
  kSetPd,
  kSetGravity,
  kSetComplete,
  kLoadForward,  // the producer starts queueing the gate path p3 -> p7 -> p8 -> p5
  kLoadReverse,  // ... or the same points backwards, p5 -> p8 -> p7 -> p3
  kStart,
};

// How a scalar is stored in the generated tables: its exact bit pattern.
template <typename S>
struct Codec;
template <>
struct Codec<fixed::Fixed> {
  using Raw = std::int64_t;
  static Raw encode(fixed::Fixed v) { return v.raw(); }
  static fixed::Fixed decode(Raw r) { return fixed::Fixed::from_raw(r); }
};
template <>
struct Codec<fixed::Q16> {
  using Raw = std::int32_t;
  static Raw encode(fixed::Q16 v) { return v.raw(); }
  static fixed::Q16 decode(Raw r) { return fixed::Q16::from_raw(r); }
};
template <>
struct Codec<float> {
  using Raw = std::uint32_t;
  static Raw encode(float v) { return std::bit_cast<Raw>(v); }
  static float decode(Raw r) { return std::bit_cast<float>(r); }
};

// Visits every scalar of an RneaModel in a fixed order (the generator writes them, the image
// reads them back), so the image runs on exactly the host's constants whatever its libm does
// with the description's cos/sin. The size check catches a field added to the model.
template <typename S, typename F>
void for_each_scalar(robot::RneaModel<S>& m, F&& f) {
  auto vec = [&](auto& v) {
    for (Eigen::Index i = 0; i < v.size(); ++i)
      f(v.data()[i]);
  };
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    f(m.kin.cos_alpha[j]);
    f(m.kin.sin_alpha[j]);
    vec(m.kin.origin_m[j]);
    f(m.kin.offset_rad[j]);
    f(m.mass_kg[j]);
    vec(m.first_moment_kgm[j]);
    vec(m.inertia_origin_kgm2[j]);
  }
  f(m.kin.tool_m);
  vec(m.armature_kgm2);
  vec(m.coulomb_Nm);
  vec(m.viscous_Nms_per_rad);
  vec(m.stribeck_Nm);
  vec(m.stribeck_velocity_sq);
  vec(m.smoothing_velocity_sq);
  vec(m.inv_stribeck_velocity);
  vec(m.inv_smoothing_velocity);
  vec(m.gravity_m_s2);
  vec(m.input_limit_qd);
  vec(m.input_limit_qdd);
}
inline constexpr std::size_t kModelScalars =
    kNumJoints * (1 + 1 + 3 + 1 + 1 + 3 + 9) + 1 + 6 * 6 + 3 + 4 * 6;
template <typename S>
inline constexpr bool kModelLayoutChecked = sizeof(robot::RneaModel<S>) == kModelScalars *
                                                                               sizeof(S);
static_assert(kModelLayoutChecked<float> && kModelLayoutChecked<fixed::Fixed> &&
                  kModelLayoutChecked<fixed::Q16>,
              "RneaModel gained a field: extend for_each_scalar");

// The producer side of the queue: one lap of the gate path, forwards or backwards, pushed as
// space frees up (what the planner thread or the bus does on a drive).
class LapFeeder {
 public:
  LapFeeder(const std::int32_t (*points)[kNumJoints], std::uint32_t count)
      : points_(points), count_(count) {}

  void load(bool reverse) {
    reverse_ = reverse;
    next_ = 0;
    active_ = true;
  }

  template <typename Queue>
  void fill(Queue& q) {
    while (active_ && next_ < count_ && q.free_slots() > 0) {
      traj::QueuedPoint p;
      const std::uint32_t k = reverse_ ? count_ - 1u - next_ : next_;
      for (std::size_t j = 0; j < kNumJoints; ++j)
        p.q_q28(static_cast<Eigen::Index>(j)) = points_[k][j];
      p.last = next_ + 1u == count_;
      if (q.push(p) != traj::RingStatus::kOk)
        return;
      ++next_;
    }
    if (next_ >= count_)
      active_ = false;
  }

 private:
  const std::int32_t (*points_)[kNumJoints];
  std::uint32_t count_;
  std::uint32_t next_ = 0;
  bool reverse_ = false;
  bool active_ = false;
};

// The controller of the scenario, built through the firmware's composition root
// (node::ControlCore: the controller owns its copy of the scenario's model constants; its
// queue feeder is unused, the lap feeder below plays the producer).
template <typename S>
struct Rig : node::ControlCore<S> {
  Rig(const robot::RneaModel<S>& m, const control::Gains<S>& g)
      : node::ControlCore<S>(
            control::make_config<S>(robot::nominal(), g, control::Method::kComplete), m) {}
};

// Applies one tick's command; refusals are part of the recording (deterministic on both).
template <typename S>
void apply(Rig<S>& rig, LapFeeder& feeder, Command c) {
  switch (c) {
    case Command::kNone:
      return;
    case Command::kEnable:
      rig.controller().enable();
      return;
    case Command::kSetPd:
      rig.controller().set_method(control::Method::kPd);
      return;
    case Command::kSetGravity:
      rig.controller().set_method(control::Method::kGravity);
      return;
    case Command::kSetComplete:
      rig.controller().set_method(control::Method::kComplete);
      return;
    case Command::kLoadForward:
      feeder.load(false);
      return;
    case Command::kLoadReverse:
      feeder.load(true);
      return;
    case Command::kStart:
      rig.controller().start();
      return;
  }
}

// One scenario tick: command, producer, controller tick.
template <typename S, typename Clock>
const control::TickOutput<S>& step(Rig<S>& rig, LapFeeder& feeder, std::uint32_t tick,
                                   const std::uint32_t (&encoder_raw)[kNumJoints], Command c,
                                   Clock& clock) {
  apply(rig, feeder, c);
  feeder.fill(rig.controller().queue());
  control::TickInput in;
  in.tick = tick;
  for (std::size_t j = 0; j < kNumJoints; ++j)
    in.encoder_raw[j] = encoder_raw[j];
  in.encoder_read_ok = true;
  return rig.controller().tick(in, clock);
}

}  // namespace ffdrive::replay
