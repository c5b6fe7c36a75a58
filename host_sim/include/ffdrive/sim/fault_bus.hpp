#pragma once
// Fault injection for the in-process CAN run (host only, tests): a CanPort wrapper that loses,
// delays, duplicates and reorders the frames one node sends, and a DrivePlant wrapper that
// freezes an encoder and keeps the arm's time running when the drive sees no SYNC.
//
//   hal::MemoryBus bus;                         // the in-memory bus of sim/can_session.hpp
//   FaultyPort drive_tx(*bus.open(), plan, 7);  // the drive node sends through the faults
//   DriveNode drive(drive_tx, plant, {});
//   each tick k:  drive_tx.set_tick(k); ... drive.service(); drive_tx.pump(); ...
//
// A plan applies to the frames whose identifier matches `only_id` (kAllIds: every frame), in
// this order: bus-down window (send answers kNetworkDown, nothing delivered), burst window and
// random loss (dropped: send answers kOk, as a lost frame on a real bus does), delay (held back
// `delay_ticks` ticks, released by pump()), reordering (held back until the next frame this
// port sends has gone out), duplication (delivered twice). Seeded: the same plan and seed give
// the same faults.

#include <cstdint>
#include <deque>
#include <random>

#include "ffdrive/hal/hal.hpp"
#include "ffdrive/sim/can_nodes.hpp"

namespace ffdrive::sim {

inline constexpr std::uint32_t kAllIds = 0xFFFFFFFFu;

struct FaultPlan {
  std::uint32_t only_id = kAllIds;  // frames the faults apply to
  double loss_probability = 0.0;    // each frame lost independently
  std::uint32_t burst_start_tick = 0;
  std::uint32_t burst_ticks = 0;  // every matching frame lost in [start, start + ticks)
  std::uint32_t delay_start_tick = 0;
  std::uint32_t delay_ticks = 0;   // matching frames delayed by this many ticks ...
  double delay_probability = 1.0;  // ... each with this probability (from delay_start_tick)
  double duplicate_probability = 0.0;
  double reorder_probability = 0.0;  // swapped with the next frame this port sends
  std::uint32_t down_start_tick = 0;
  std::uint32_t down_ticks = 0;  // this node's sends fail with kNetworkDown in the window
};

struct FaultCounts {
  std::uint32_t frames = 0;  // frames offered by the node
  std::uint32_t lost = 0;    // random loss and bursts
  std::uint32_t delayed = 0;
  std::uint32_t duplicated = 0;
  std::uint32_t reordered = 0;
  std::uint32_t refused_down = 0;
};

class FaultyPort final : public hal::CanPort {
 public:
  FaultyPort(hal::CanPort& inner, const FaultPlan& plan, std::uint64_t seed)
      : inner_(inner), plan_(plan), rng_(seed) {}

  void set_tick(std::uint32_t tick) { tick_ = tick; }
  void set_plan(const FaultPlan& plan) { plan_ = plan; }

  hal::CanStatus send(const hal::CanFrame& f) override {
    ++counts_.frames;
    const bool match = plan_.only_id == kAllIds || f.id == plan_.only_id;
    if (match && in_window(plan_.down_start_tick, plan_.down_ticks)) {
      ++counts_.refused_down;
      return hal::CanStatus::kNetworkDown;
    }
    if (match &&
        (in_window(plan_.burst_start_tick, plan_.burst_ticks) || chance(plan_.loss_probability))) {
      ++counts_.lost;
      return hal::CanStatus::kOk;  // gone on the wire: the sender cannot know
    }
    if (match && plan_.delay_ticks > 0u && tick_ >= plan_.delay_start_tick &&
        chance(plan_.delay_probability)) {
      ++counts_.delayed;
      delayed_.push_back({tick_ + plan_.delay_ticks, f});
      return hal::CanStatus::kOk;
    }
    if (match && !holding_ && chance(plan_.reorder_probability)) {
      ++counts_.reordered;
      held_ = f;
      holding_ = true;
      return hal::CanStatus::kOk;
    }
    const hal::CanStatus r = forward(f);
    if (holding_) {  // the held frame goes out behind this one
      holding_ = false;
      forward(held_);
    }
    if (match && chance(plan_.duplicate_probability)) {
      ++counts_.duplicated;
      forward(f);
    }
    return r;
  }

  hal::CanStatus receive(hal::CanFrame& f) override { return inner_.receive(f); }

  // Releases the delayed frames that are due at the current tick (oldest first).
  void pump() {
    while (!delayed_.empty() && delayed_.front().release_tick <= tick_) {
      forward(delayed_.front().frame);
      delayed_.pop_front();
    }
  }

  const FaultCounts& counts() const { return counts_; }

 private:
  struct Delayed {
    std::uint32_t release_tick;
    hal::CanFrame frame;
  };

  bool in_window(std::uint32_t start, std::uint32_t ticks) const {
    return ticks > 0u && tick_ >= start && tick_ - start < ticks;
  }
  bool chance(double p) {
    if (p <= 0.0)
      return false;
    return std::uniform_real_distribution<double>(0.0, 1.0)(rng_) < p;
  }
  hal::CanStatus forward(const hal::CanFrame& f) { return inner_.send(f); }

  hal::CanPort& inner_;
  FaultPlan plan_;
  std::mt19937_64 rng_;
  std::uint32_t tick_ = 0;
  std::deque<Delayed> delayed_;
  hal::CanFrame held_;
  bool holding_ = false;
  FaultCounts counts_;
};

// Wraps the drive node's plant: freezes one encoder from a millisecond on (a stuck sensor), and
// keeps the arm's time running when the drive got no SYNC. On this simulated bus the drive's
// clock is the SYNC; a real arm's time goes on. So the runner tells the wrapper the tick
// (set_due): a reading of the encoders (the drive answering a SYNC) and catch_up() first run
// the milliseconds the drive missed, with the last torque held for `hold_limit_ticks` ticks
// (the drive's own command timeout), then with the torque removed.
class FaultyDrivePlant final : public DrivePlant {
 public:
  static constexpr std::size_t kNoJoint = kNumJoints;

  FaultyDrivePlant(DrivePlant& inner, std::uint32_t hold_limit_ticks)
      : inner_(inner), hold_limit_ticks_(hold_limit_ticks) {}

  // From the plant's millisecond `from_step` on, joint `joint`'s encoder repeats its value.
  void stick_encoder(std::size_t joint, std::uint64_t from_step) {
    stuck_joint_ = joint;
    stuck_from_step_ = from_step;
  }

  // The milliseconds the arm has lived through at this tick.
  void set_due(std::uint64_t steps) { due_ = steps; }

  void set_motor_torque(const JointVec<double>& motor_torque_Nm) override {
    torque_ = motor_torque_Nm;
    inner_.set_motor_torque(motor_torque_Nm);
  }
  void advance_1ms() override {
    inner_.advance_1ms();
    ++steps_;
    idle_run_ = 0;
  }
  std::array<std::uint32_t, kNumJoints> encoders() const override {
    catch_up();
    std::array<std::uint32_t, kNumJoints> e = inner_.encoders();
    if (stuck_joint_ < kNumJoints) {
      if (steps_ < stuck_from_step_)
        frozen_ = e[stuck_joint_];
      else
        e[stuck_joint_] = frozen_;
    }
    return e;
  }
  std::uint8_t saturated_mask() const override { return inner_.saturated_mask(); }
  JointVec<double> motor_torque_actual_Nm() const override {
    catch_up();
    return inner_.motor_torque_actual_Nm();
  }
  void set_brakes(const std::array<bool, kNumJoints>& engaged) override {
    inner_.set_brakes(engaged);
  }
  void record(LogRow& row) const override { inner_.record(row); }

  // Runs the plant up to the due milliseconds when the drive did not.
  void catch_up() const {
    while (steps_ < due_) {
      if (++idle_run_ > hold_limit_ticks_)
        inner_.set_motor_torque(JointVec<double>::Zero());
      else
        inner_.set_motor_torque(torque_);
      inner_.advance_1ms();
      ++steps_;
      ++idle_steps_;
    }
  }

  std::uint64_t steps() const { return steps_; }
  std::uint64_t idle_steps() const { return idle_steps_; }  // run by catch_up

 private:
  DrivePlant& inner_;
  std::uint32_t hold_limit_ticks_;
  JointVec<double> torque_ = JointVec<double>::Zero();
  std::uint64_t due_ = 0;
  // The catch-up runs from the const encoder read (the moment the drive answers a SYNC).
  mutable std::uint64_t steps_ = 0, idle_steps_ = 0;
  mutable std::uint32_t idle_run_ = 0;
  std::size_t stuck_joint_ = kNoJoint;
  std::uint64_t stuck_from_step_ = 0;
  mutable std::uint32_t frozen_ = 0;
};

}  // namespace ffdrive::sim
