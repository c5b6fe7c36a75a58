#pragma once
// The 1 ms control tick (docs/architecture.md; paper eq. 1, 11–12, 16–17):
//
//   encoder counts -> joint angles (gear, zero, sense; integers)
//   -> reference (q*, q̇*, q̈*) from the difference queue (or the held point)
//   -> feedforward by method: none | G(q*) | M(q*)q̈* + C(q*, q̇*)q̇* + G(q*) + F(q̇*) (one chain)
//   -> PD on the measured state -> torque limits -> motor torque commands
//
// `Controller<S>` is templated on the scalar (double reference, float on the M4F, fixed point
// on the M3). It owns no hardware: `tick` takes the encoder counts and a cycle counter and
// returns the motor torques; the caller (ISR on target, lockstep loop on host) moves them.
// No heap, no exceptions, bounded time: every branch of the tick does the same work or less.
//
// Load data: built with the arm's own link 6 (no payload), the controller owns its payload
// (robot/payload.hpp): set_payload() validates a new one and, outside tracking and stopping,
// rebuilds link 6 of the feedforward's model = arm + payload at the next tick boundary.

#include <atomic>
#include <cstdint>
#include <cstdlib>

#include "ffdrive/control/config.hpp"
#include "ffdrive/control/encoder.hpp"
#include "ffdrive/control/feedforward.hpp"
#include "ffdrive/control/reference.hpp"
#include "ffdrive/control/state_machine.hpp"
#include "ffdrive/math.hpp"
#include "ffdrive/robot/payload.hpp"
#include "ffdrive/traj/angle_q28.hpp"

namespace ffdrive::control {

struct TickInput {
  std::uint32_t tick = 0;  // the tick number, passed in (time is an argument)
  std::array<std::uint32_t, kNumJoints> encoder_raw{};
  bool encoder_read_ok = true;  // false: the encoder interface itself reported an error
  // False when no new feedback arrived for this tick (a lost or late frame on the bus): the
  // controller coasts on the last speed, and latches kWatchdog after watchdog_ticks of it.
  bool feedback_fresh = true;
  // The drive reports that it removed torque on its own (its fault or command-timeout bit):
  // latches kDriveFault so the firmware never believes it holds an arm nobody holds.
  bool drive_fault = false;
};

template <typename S>
struct TickOutput {
  std::array<S, kNumJoints> motor_torque_Nm{};  // to the current loops (motor side)
  bool power_stage_on = false;
};

// The refusal a payload's first broken rule maps to (the reply result on the bus).
constexpr Refusal refusal_of(robot::PayloadError e) {
  switch (e) {
    case robot::PayloadError::kOk:
      return Refusal::kNone;
    case robot::PayloadError::kNonFinite:
      return Refusal::kBadArgument;
    case robot::PayloadError::kMassOutOfRange:
      return Refusal::kPayloadMass;
    case robot::PayloadError::kComTooFar:
      return Refusal::kPayloadCom;
    case robot::PayloadError::kInertiaNotSymmetric:
    case robot::PayloadError::kInertiaOutOfRange:
    case robot::PayloadError::kInertiaNotPositive:
      return Refusal::kPayloadInertia;
    case robot::PayloadError::kTriangleInequality:
      return Refusal::kPayloadTriangle;
    case robot::PayloadError::kInertiaWithoutMass:
      return Refusal::kPayloadInertiaWithoutMass;
  }
  return Refusal::kBadArgument;
}

template <typename S>
class Controller {
 public:
  using Queue = typename ReferenceStage<S>::Queue;
  static constexpr std::size_t kPayloadLink = kNumJoints - 1;  // link 6 carries the payload

  Controller(const ControllerConfig<S>& config, const typename Feedforward<S>::Model& model)
      : config_(config), feedforward_(model) {
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      calibration_[j] = make_encoder_calibration(config.counts_per_joint_rev[j],
                                                 config.zero_counts[j], config.direction[j]);
      gear_[j] = math::Divisor<S>(config.gear_ratio(static_cast<Eigen::Index>(j)));
    }
    reference_.set_limits(config.reference_limits);
    status_.method = config.method;
    method_from_ = config.method;
  }

  // With load data: `model` is taken for everything but link 6, which is rebuilt from
  // arm_link6 — the arm's own link 6 WITHOUT any payload (robot::link_parameters(arm, 5)) —
  // plus the payload, none to begin with; set_payload() tells the controller its payload.
  Controller(const ControllerConfig<S>& config, const typename Feedforward<S>::Model& model,
             const robot::InertialParams& arm_link6)
      : Controller(config, model) {
    has_load_data_ = true;
    arm_link6_ = arm_link6;
    feedforward_.set_link(kPayloadLink, robot::link_constants<S>(arm_link6));
  }

  // ---- Commands (outside the tick, same thread or between ticks) ----

  // Torque on only with gains inside their bounds (those of the configuration are not checked
  // at construction): kGainAboveBound / kGainBelowMinimum before the state.
  Refusal enable() {
    if (status_.state == State::kDisabled) {
      const Refusal g = check_gains(config_.gains, true);
      if (g != Refusal::kNone)
        return refuse(g);
    }
    return offer(Event::kCmdEnable);
  }
  Refusal disable() { return offer(Event::kCmdDisable); }

  // Starts the queued trajectory from the held point.
  Refusal start() {
    if (status_.state == State::kHolding) {
      traj::JointVecQ28 first;
      if (!reference_.peek_first(first))
        return refuse(Refusal::kNoTrajectory);
      for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(kNumJoints); ++j) {
        const S gap = traj::q28_to_rad<S>(static_cast<std::int64_t>(first(j)) - hold_q28_(j));
        if (gap > config_.start_tolerance_rad || -gap > config_.start_tolerance_rad) {
          return refuse(Refusal::kStartTooFar);
        }
      }
    }
    const Refusal r = offer(Event::kCmdStart);
    if (r == Refusal::kNone)
      reference_.start();
    return r;
  }

  Refusal stop() {
    const Refusal r = offer(Event::kCmdStop);
    if (r == Refusal::kNone)
      reference_.begin_stop(config_.stop_ramp_ticks);
    return r;
  }

  Refusal set_method(Method m) {
    switch (m) {
      case Method::kPd:
      case Method::kGravity:
      case Method::kComplete:
        break;
      default:
        return refuse(Refusal::kBadArgument);
    }
    const Refusal r = offer(Event::kCmdSetMethod);
    if (r != Refusal::kNone)
      return r;
    if (m != status_.method) {
      // Blend from what is applied now to the new law: no torque step at a switch.
      method_from_ = status_.method;
      blend_left_ = config_.method_blend_ticks;
      status_.method = m;
    }
    return r;
  }

  // Checked in this order: every gain a number >= 0 (kBadArgument), within the joint's bounds
  // (kGainAboveBound), the state (disabled or holding), and with torque on (holding) Kp at
  // least its minimum (kGainBelowMinimum). Refused, the gains in force stay.
  Refusal set_gains(const Gains<S>& g) {
    for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(kNumJoints); ++j) {
      // Negative or NaN (fails >=) gains never reach the tick.
      if (!(g.kp_Nm_per_rad(j) >= S(0)) || !(g.kd_Nms_per_rad(j) >= S(0)))
        return refuse(Refusal::kBadArgument);
    }
    if (const Refusal b = check_gains(g, false); b != Refusal::kNone)
      return refuse(b);
    if (transition(status_.state, Event::kCmdSetGains).refusal != Refusal::kNone)
      return refuse(Refusal::kWrongState);
    if (torque_enabled(status_.state)) {
      if (const Refusal m = check_gains(g, true); m != Refusal::kNone)
        return refuse(m);
    }
    const Refusal r = offer(Event::kCmdSetGains);
    if (r == Refusal::kNone)
      config_.gains = g;
    return r;
  }

  // New load data. Checked in this order: load data at all (kNoLoadData), the payload's rules
  // (robot::validate_payload, one refusal per rule), the state (kWrongState while tracking or
  // stopping: the model of a motion stays one model), a change still waiting (kPayloadPending).
  // Accepted, link 6 = arm + payload is converted here and copied into the model at the start
  // of the next tick, so every tick runs on one whole model (no allocation).
  Refusal set_payload(const robot::Payload& p) {
    if (!has_load_data_)
      return refuse(Refusal::kNoLoadData);
    const robot::PayloadError e = robot::validate_payload(p);
    if (e != robot::PayloadError::kOk)
      return refuse(refusal_of(e));
    if (transition(status_.state, Event::kCmdSetPayload).refusal != Refusal::kNone)
      return refuse(Refusal::kWrongState);
    // The tick clears the flag once it has copied the constants (acquire / release: the
    // constants are complete before the tick can see the flag, even from an interrupt).
    if (payload_pending_.load(std::memory_order_acquire))
      return refuse(Refusal::kPayloadPending);
    const Refusal r = offer(Event::kCmdSetPayload);
    if (r != Refusal::kNone)
      return r;
    robot::InertialParams link6 = arm_link6_;
    const robot::InertialParams add = robot::inertial_parameters(p);
    for (std::size_t k = 0; k < link6.size(); ++k)
      link6[k] += add[k];  // linear in the parameters: arm + payload (parallel-axis theorem)
    pending_link6_ = robot::link_constants<S>(link6);
    pending_payload_ = p;
    payload_pending_.store(true, std::memory_order_release);
    return r;
  }

  // The payload the model carries now (a pending change counts once its tick has run).
  const robot::Payload& payload() const { return payload_; }
  bool has_load_data() const { return has_load_data_; }
  bool payload_pending() const { return payload_pending_.load(std::memory_order_acquire); }
  const typename Feedforward<S>::Model& model() const { return feedforward_.model(); }

  // The last tick's feedforward as the four terms of eq. 16 apart — G(q*), M(q*)q̈*,
  // C(q*, q̇*)q̇*, F(q̇*) — at the point the tick evaluated, each weighted as the tick applied it
  // (zero where the method applies none; the category-1 hold's G(q) as gravity). Their sum is
  // status().torque.feedforward to rounding. For logs and telemetry, between ticks: the split
  // costs about three RNEA chains where the tick computes one. `ws` is the caller's workspace.
  FeedforwardTerms<S> feedforward_terms(robot::RneaData<S>& ws) const {
    FeedforwardTerms<S> t;
    if (ff_weight_gravity_ == S(0) && ff_weight_motion_ == S(0))
      return t;
    const robot::TorqueTerms<S>& terms = feedforward_.terms(ws, ff_q_, ff_qd_, ff_qdd_);
    t.gravity = terms.gravity * ff_weight_gravity_;
    t.inertial = terms.inertial * ff_weight_motion_;
    t.coriolis = terms.coriolis * ff_weight_motion_;
    t.friction = terms.friction * ff_weight_motion_;
    return t;
  }

  Refusal clear_fault() {
    if (status_.state == State::kFault && active_causes() != 0u) {
      return refuse(Refusal::kCauseActive);
    }
    const Refusal r = offer(Event::kCmdClearFault);
    if (r == Refusal::kNone) {
      status_.faults = 0u;
      status_.fault_torque_off = false;
      status_.fault_hold_left = 0;
      // Re-reference the encoders on the next reading (a glitch fault may have left the
      // coasted position off the true one).
      for (auto& e : encoder_)
        e = JointEncoder{};
      first_read_done_ = false;
      glitch_run_.fill(0);
      zero_run_.fill(0);
      since_accepted_.fill(0);
      speed_unknown_.fill(false);
      feedback_gap_.fill(false);
    }
    return r;
  }

  // The reference queue's producer side (planner or bus): see ReferenceStage.
  Queue& queue() { return reference_.queue(); }

  // ---- The tick ----

  template <typename CycleCounter>
  const TickOutput<S>& tick(const TickInput& in, CycleCounter& clock) {
    const std::uint32_t t0 = clock.cycle_count();
    std::uint32_t t_prev = t0;
    auto lap = [&](Stage s) {
      const std::uint32_t now = clock.cycle_count();
      const std::uint32_t dt = now - t_prev;  // wrapping counter: unsigned difference
      auto& tm = status_.timers;
      tm.last_cycles[static_cast<std::size_t>(s)] = dt;
      if (dt > tm.max_cycles[static_cast<std::size_t>(s)]) {
        tm.max_cycles[static_cast<std::size_t>(s)] = dt;
      }
      t_prev = now;
    };

    status_.tick = in.tick;
    apply_pending_payload();  // the tick boundary: a payload change takes effect here or not at all
    read_encoders(in);
    lap(Stage::kEncoders);

    update_reference();
    lap(Stage::kReference);

    compute_feedforward();
    lap(Stage::kFeedforward);

    compute_feedback();
    lap(Stage::kFeedback);

    write_output();
    lap(Stage::kOutput);

    auto& tm = status_.timers;
    tm.tick_last_cycles = t_prev - t0;
    if (tm.tick_last_cycles > tm.tick_max_cycles)
      tm.tick_max_cycles = tm.tick_last_cycles;
    if (tm.tick_last_cycles > config_.tick_budget_cycles) {
      ++tm.overruns;
      status_.fault_history |= bits(Fault::kTickOverrun);
    }
    return output_;
  }

  const ControllerStatus<S>& status() const { return status_; }
  const ControllerConfig<S>& config() const { return config_; }
  State state() const { return status_.state; }

 private:
  static constexpr Eigen::Index kN = static_cast<Eigen::Index>(kNumJoints);

  void apply_pending_payload() {
    if (!payload_pending_.load(std::memory_order_acquire))
      return;
    feedforward_.set_link(kPayloadLink, pending_link6_);
    payload_ = pending_payload_;
    ++status_.payload_changes;
    payload_pending_.store(false, std::memory_order_release);
  }

  // Gains against config_.gain_bounds: above a maximum (Kp, Kd, or Kp above Kd / T) ->
  // kGainAboveBound; with `torque_on`, Kp below its minimum -> kGainBelowMinimum. NaN fails
  // every comparison: refused.
  Refusal check_gains(const Gains<S>& g, bool torque_on) const {
    const GainBounds<S>& b = config_.gain_bounds;
    for (Eigen::Index j = 0; j < kN; ++j) {
      const S kp = g.kp_Nm_per_rad(j);
      const S kd = g.kd_Nms_per_rad(j);
      if (!(kp <= b.kp_max_Nm_per_rad(j)) || !(kd <= b.kd_max_Nms_per_rad(j)) ||
          !(kp * b.kd_per_kp_min_s <= kd))
        return Refusal::kGainAboveBound;
    }
    if (torque_on) {
      for (Eigen::Index j = 0; j < kN; ++j) {
        if (!(g.kp_Nm_per_rad(j) >= b.kp_min_Nm_per_rad(j)))
          return Refusal::kGainBelowMinimum;
      }
    }
    return Refusal::kNone;
  }

  Refusal refuse(Refusal r) {
    status_.last_refusal = r;
    ++status_.refused_commands;
    return r;
  }

  Refusal offer(Event e) {
    const Transition t = transition(status_.state, e);
    if (t.refusal != Refusal::kNone)
      return refuse(t.refusal);
    enter(t.next);
    status_.last_refusal = Refusal::kNone;
    return Refusal::kNone;
  }

  // Latches a fault and starts its reaction (faults.hpp gives each one's stop category).
  void raise(Fault f) {
    const bool first = status_.state != State::kFault;
    status_.faults |= bits(f);
    status_.fault_history |= bits(f);
    if (first) {
      enter(transition(status_.state, Event::kFaultDetected).next);
      fault_hold_q28_ = q_q28_;   // category 1 holds where the arm is at the fault
      prev_error_q28_.setZero();  // the hold's error starts at zero: no D-term kick
      status_.fault_hold_left = config_.fault_hold_ticks;
      status_.fault_torque_off = false;
    }
    switch (stop_category(f)) {
      case StopCategory::kCat0:
        status_.fault_torque_off = true;  // power stage off at once
        break;
      case StopCategory::kCat1:
      case StopCategory::kCat2:
        break;
    }
  }

  // Causes still present now (a fault clears only once its cause is gone).
  std::uint32_t active_causes() const {
    std::uint32_t c = 0;
    if (!encoders_ok_)
      c |= bits(Fault::kEncoderInvalid);
    if (status_.stale_ticks > 0u)
      c |= bits(Fault::kWatchdog);
    if (outside_position_limits_)
      c |= bits(Fault::kPositionLimit);
    if (drive_fault_now_)
      c |= bits(Fault::kDriveFault);
    return c;
  }

  // The causes that end a category-1 hold in torque off: as active_causes(), but the feedback
  // watchdog only while the feedback has again been missing for longer than its tolerance —
  // one late frame on the tick the hold runs out must not drop the arm.
  std::uint32_t persisting_causes() const {
    std::uint32_t c = active_causes() & ~bits(Fault::kWatchdog);
    if (status_.stale_ticks > config_.watchdog_ticks)
      c |= bits(Fault::kWatchdog);
    return c;
  }

  // Torque is being produced by the fault reaction (category 1 hold) this tick.
  bool fault_holding() const { return status_.state == State::kFault && !status_.fault_torque_off; }

  void enter(State next) {
    const State prev = status_.state;
    status_.state = next;
    if (next == State::kHolding && prev != State::kHolding) {
      // Hold where the reference is now (end of path, stop point) or where the arm is.
      hold_q28_ = (prev == State::kTracking || prev == State::kStopping) ? ref_q28_ : q_q28_;
      reference_.flush();
    }
    if (next == State::kDisabled || next == State::kFault)
      reference_.flush();
  }

  // Encoder counts -> joint angles, with the plausibility checks of docs/reliability.md: a
  // reading whose step is physically impossible is rejected and coasted over (no spike reaches
  // the position or its differences), two in a row latch kEncoderInvalid; a counter that stops
  // dead from speed is stuck; stale feedback is coasted through up to the watchdog.
  void read_encoders(const TickInput& in) {
    encoders_ok_ = in.encoder_read_ok;
    const bool fresh = in.encoder_read_ok && in.feedback_fresh;
    if (fresh) {
      status_.stale_ticks = 0;
    } else if (first_read_done_) {
      ++status_.stale_ticks;
      if (status_.stale_ticks > status_.max_stale_ticks) {
        status_.max_stale_ticks = status_.stale_ticks;
      }
    }
    bool implausible = false;
    bool rereferenced = false;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      JointEncoder& enc = encoder_[j];
      bool accepted = false;   // this tick's reading of the joint was taken
      std::uint32_t span = 1;  // ticks since the previous accepted reading
      if (!enc.initialised()) {
        if (fresh) {
          enc.init(in.encoder_raw[j]);
          accepted = true;
        }
      } else if (!fresh) {
        // Coast at the last speed through a short gap; once the watchdog has latched the
        // estimate stops where it is (extrapolating further would let the hold's PD chase a
        // position that runs away at the speed of the latch).
        if (status_.stale_ticks <= config_.watchdog_ticks) {
          enc.coast();
        }
        ++since_accepted_[j];
        feedback_gap_[j] = true;
      } else if (since_accepted_[j] > config_.watchdog_ticks) {
        // Feedback is back after the watchdog: the estimate is stale by design, so the reading
        // re-references the joint instead of being judged against it.
        // (modular difference from the last accepted reading: exact across any gap shorter
        // than half the counter range).
        enc.rereference(in.encoder_raw[j]);
        accepted = true;
        since_accepted_[j] = 0;
        glitch_run_[j] = 0;
        zero_run_[j] = 0;
        speed_unknown_[j] = true;
        feedback_gap_[j] = false;
        rereferenced = true;
      } else {
        // Ticks since the last accepted reading of this joint (more after coasting).
        const std::uint32_t ticks = 1u + since_accepted_[j];
        const std::int64_t total = enc.step_to(in.encoder_raw[j]);
        const std::int64_t expected = static_cast<std::int64_t>(enc.last_step()) * ticks;
        const std::int64_t change = total - expected;
        const std::int64_t max_change =
            static_cast<std::int64_t>(config_.max_step_change_counts[j]) * ticks * ticks;
        // The step is judged against the last speed; the first reading after a re-reference has
        // none to be judged against (a true reading after a long gap is not a glitch: it would
        // latch kEncoderInvalid, category 0, and drop the arm), so it sets the speed, and an
        // impossible step still trips the velocity limit below.
        const bool glitch = first_read_done_ && !speed_unknown_[j] && max_change > 0 &&
                            (change > max_change || -change > max_change);
        if (glitch) {
          enc.coast();
          ++since_accepted_[j];
          ++status_.encoder_glitches;
          if (++glitch_run_[j] >= 2u)
            implausible = true;
        } else {
          glitch_run_[j] = 0;
          since_accepted_[j] = 0;
          // The reading that ends a feedback gap gives the position exactly, but as speed only
          // the gap's mean (a drive holding a stale torque through it may have changed the
          // speed by more than one tick's allowance): like a re-reference, the next reading
          // sets the speed instead of being judged against it.
          speed_unknown_[j] = feedback_gap_[j];
          feedback_gap_[j] = false;
          // Stuck: exact zero steps right after a step of a moving joint, while the
          // controller drives the arm. Without its torque (disabled, a fault's torque off)
          // the holding brakes close and stop the joints dead: no evidence, the count starts
          // again (seen over vcan: a disable from motion latched category 0, the next enable
          // was refused).
          if (total == 0 && produced_torque_) {
            if (zero_run_[j] == 0u)
              moving_step_[j] = enc.last_step();
            ++zero_run_[j];
            if (zero_run_[j] >= config_.stuck_ticks &&
                std::abs(static_cast<std::int64_t>(moving_step_[j])) >= stuck_step_counts(j)) {
              implausible = true;
            }
          } else {
            zero_run_[j] = 0;
          }
          enc.update(in.encoder_raw[j], ticks);
          accepted = true;
          span = ticks;
        }
      }
      const std::int64_t q = enc.angle_q28(calibration_[j]);
      const auto i = static_cast<Eigen::Index>(j);
      // Velocity from the exact integer difference of consecutive angles.
      std::int64_t step_q28 = q - q_q28_(i);
      if (span > 1u) {
        // The first reading after coasted ticks corrects the estimate by what the coasting got
        // wrong: that correction is not motion (a joint slowed by a quick stop would read as a
        // speed spike, latch kVelocityLimit and kick the D term). The speed is the mean over
        // the span since the last reading, and the error's difference is taken against it.
        const std::int64_t mean_step_q28 = (q - accepted_q28_[j]) / static_cast<std::int64_t>(span);
        prev_error_q28_(i) -= step_q28 - mean_step_q28;
        step_q28 = mean_step_q28;
      }
      if (accepted)
        accepted_q28_[j] = q;
      qd_meas_(i) = per_tick_(step_q28);
      q_q28_(i) = q;
      status_.q_rad(i) = traj::q28_to_rad<S>(q);
    }
    if (!first_read_done_ || rereferenced) {
      // No speed across a re-reference, and no D-term kick from the position step.
      qd_meas_.setZero();
      first_read_done_ = first_read_done_ || fresh;
      if (rereferenced) {
        // A hold that ran blind holds where the arm really is now (pulling it back to the
        // point estimated at the latch would move it again).
        if (fault_holding())
          fault_hold_q28_ = q_q28_;
        const auto& target = fault_holding() ? fault_hold_q28_ : ref_q28_;
        prev_error_q28_ = target - q_q28_;
      }
    }
    status_.qd_rad_s = qd_meas_;
    if (status_.state == State::kBoot) {
      if (fresh)
        offer(Event::kEncodersValid);
      return;
    }
    if (!encoders_ok_ || implausible)
      raise(Fault::kEncoderInvalid);
    drive_fault_now_ = in.drive_fault;
    if (in.drive_fault && (torque_enabled(status_.state) || fault_holding())) {
      raise(Fault::kDriveFault);
    }
    if (status_.stale_ticks > config_.watchdog_ticks)
      raise(Fault::kWatchdog);
    // Limits on the measured state, every tick.
    outside_position_limits_ = false;
    bool too_fast = false;
    for (Eigen::Index j = 0; j < kN; ++j) {
      const S q = status_.q_rad(j);
      if (q < config_.q_min_rad(j) - config_.position_margin_rad(j) ||
          q > config_.q_max_rad(j) + config_.position_margin_rad(j)) {
        outside_position_limits_ = true;
      }
      if (qd_meas_(j) > config_.max_velocity_rad_s(j) ||
          -qd_meas_(j) > config_.max_velocity_rad_s(j)) {
        too_fast = true;
      }
    }
    if (outside_position_limits_ && status_.state != State::kDisabled) {
      raise(Fault::kPositionLimit);
    }
    if (too_fast && status_.state != State::kDisabled)
      raise(Fault::kVelocityLimit);
  }

  // Counts per tick of a joint moving at stuck_velocity_rad_s.
  std::int64_t stuck_step_counts(std::size_t j) const {
    return static_cast<std::int64_t>(static_cast<double>(config_.stuck_velocity_rad_s) * kTick_s *
                                     config_.counts_per_joint_rev[j] /
                                     (2.0 * 3.14159265358979323846)) +
           1;
  }

  void update_reference() {
    switch (status_.state) {
      case State::kBoot:
      case State::kDisabled:
      case State::kFault:
        // Follow the arm so that enabling is bumpless.
        ref_q28_ = q_q28_;
        qd_ref_.setZero();
        qdd_ref_.setZero();
        break;
      case State::kHolding:
        ref_q28_ = hold_q28_;
        qd_ref_.setZero();
        qdd_ref_.setZero();
        break;
      case State::kTracking:
      case State::kStopping: {
        const RefSample<S> r = reference_.next();
        switch (r.status) {
          case RefStatus::kOk:
          case RefStatus::kLast:
          case RefStatus::kStopped:
            for (Eigen::Index j = 0; j < kN; ++j)
              ref_q28_(j) = r.q_q28(j);
            qd_ref_ = r.qd_rad_s;
            qdd_ref_ = r.qdd_rad_s2;
            ++status_.reference_index;
            if (r.status == RefStatus::kLast) {
              offer(status_.state == State::kTracking ? Event::kTrajectoryDone : Event::kStopDone);
            } else if (r.status == RefStatus::kStopped) {
              offer(Event::kStopDone);
            }
            break;
          case RefStatus::kInvalid:
            // A point outside Table 1 or jumping too far: refused, never tracked.
            qd_ref_.setZero();
            qdd_ref_.setZero();
            raise(Fault::kReferenceInvalid);
            break;
          case RefStatus::kUnderflow:
            // Keep the last point; the trajectory is broken: controlled stop (cat. 1).
            qd_ref_.setZero();
            qdd_ref_.setZero();
            raise(Fault::kQueueUnderflow);
            break;
        }
        break;
      }
    }
    for (Eigen::Index j = 0; j < kN; ++j)
      status_.q_ref_rad(j) = traj::q28_to_rad<S>(ref_q28_(j));
    status_.qd_ref_rad_s = qd_ref_;
    status_.qdd_ref_rad_s2 = qdd_ref_;
  }

  void compute_feedforward() {
    auto& tq = status_.torque;
    if (fault_holding()) {
      // Category 1: hold the arm against gravity on the measured state (the reference is gone).
      ff_q_ = status_.q_rad;
      ff_qd_.setZero();
      ff_qdd_.setZero();
      ff_weight_gravity_ = S(1);
      ff_weight_motion_ = S(0);
      tq.feedforward = feedforward_.gravity(ff_q_);
      return;
    }
    ff_weight_gravity_ = S(0);
    ff_weight_motion_ = S(0);
    if (!torque_enabled(status_.state)) {
      tq.feedforward.setZero();
      return;
    }
    if (blend_left_ == 0u && status_.method == Method::kPd) {
      // PD alone applies no feedforward: no point to evaluate (ff_q_ & co. are read only with a
      // non-zero weight). The jerk term still needs this tick's q̈*.
      prev_qdd_ref_ = qdd_ref_;
      tq.feedforward.setZero();
      return;
    }
    // On the reference, never on the measured state (paper eq. 16–17). The current loops hold
    // this torque for the whole tick [t_k, t_k + T), so the reference is taken at the middle of
    // the tick, t_k + T/2 (Taylor step; the jerk from the backward difference of q̈*).
    // Evaluated at t_k, the applied acceleration lags the path by T/2, i.e. jerk·T/2 of
    // acceleration error all through the S-curve's jerk phases.
    if (config_.feedforward_half_tick_lead) {
      for (Eigen::Index j = 0; j < kN; ++j) {
        const S dqdd = qdd_ref_(j) - prev_qdd_ref_(j);  // = jerk·T
        ff_q_(j) =
            status_.q_ref_rad(j) + half_T_.times(qd_ref_(j)) + half_T2_over_2_.times(qdd_ref_(j));
        ff_qd_(j) = qd_ref_(j) + half_T_.times(qdd_ref_(j));
        ff_qdd_(j) = qdd_ref_(j) + dqdd * half_;
      }
    } else {
      ff_q_ = status_.q_ref_rad;
      ff_qd_ = qd_ref_;
      ff_qdd_ = qdd_ref_;
    }
    prev_qdd_ref_ = qdd_ref_;
    // Only what the method applies is computed: nothing, G alone, or the one RNEA chain of
    // eq. 16. During a method blend both laws are in play: the chain and G apart.
    if (blend_left_ == 0u) {
      switch (status_.method) {
        case Method::kPd:
          tq.feedforward.setZero();
          return;
        case Method::kGravity:
          ff_weight_gravity_ = S(1);
          tq.feedforward = feedforward_.gravity(ff_q_);
          return;
        case Method::kComplete:
          ff_weight_gravity_ = S(1);
          ff_weight_motion_ = S(1);
          tq.feedforward = feedforward_.total(ff_q_, ff_qd_, ff_qdd_);
          return;
      }
    }
    S w_new = S(1);
    if (blend_left_ > 0u) {
      w_new = S(1) - S(static_cast<std::int32_t>(blend_left_)) /
                         S(static_cast<std::int32_t>(config_.method_blend_ticks + 1u));
      --blend_left_;
    }
    const S w_old = S(1) - w_new;
    ff_weight_gravity_ = weight(status_.method, true) * w_new + weight(method_from_, true) * w_old;
    ff_weight_motion_ = weight(status_.method, false) * w_new + weight(method_from_, false) * w_old;
    tq.feedforward = feedforward_.total(ff_q_, ff_qd_, ff_qdd_);  // copied: G reuses the workspace
    const JointVec<S>& g = feedforward_.gravity(ff_q_);
    for (Eigen::Index j = 0; j < kN; ++j) {
      tq.feedforward(j) =
          g(j) * ff_weight_gravity_ + (tq.feedforward(j) - g(j)) * ff_weight_motion_;
    }
  }

  // Share of the gravity term (gravity = true) or of the motion terms in each method.
  static S weight(Method m, bool gravity) {
    switch (m) {
      case Method::kPd:
        return S(0);
      case Method::kGravity:
        return gravity ? S(1) : S(0);
      case Method::kComplete:
        return S(1);
    }
    return S(0);
  }

  void compute_feedback() {
    auto& tq = status_.torque;
    for (Eigen::Index j = 0; j < kN; ++j) {
      // Position error from the exact integer difference of the Q3.28 angles, then scaled.
      const std::int64_t target = fault_holding() ? fault_hold_q28_(j) : ref_q28_(j);
      const std::int64_t e_q28 = target - q_q28_(j);
      const S e = traj::q28_to_rad<S>(e_q28);
      status_.error_rad(j) = e;
      // ė = q̇* − q̇ as the backward difference of the error (eq. 1's D term): reference and
      // measurement differenced over the same interval. Mixing the five-point q̇* (exact at
      // t_k) with the encoder's backward difference (the mean over the last tick, i.e. at
      // t_k − T/2) would inject Kd·q̈·T/2 of false torque whenever the arm accelerates.
      const S e_dot = per_tick_(e_q28 - prev_error_q28_(j));
      prev_error_q28_(j) = e_q28;
      // Kp on the exact integer error (a fixed-point S keeps every encoder count of it).
      tq.pd(j) = traj::q28_gain(config_.gains.kp_Nm_per_rad(j), e_q28) +
                 config_.gains.kd_Nms_per_rad(j) * e_dot;
      if (torque_enabled(status_.state) &&
          (e > config_.max_following_error_rad(j) || -e > config_.max_following_error_rad(j))) {
        raise(Fault::kFollowingError);
      }
    }
  }

  void write_output() {
    auto& tq = status_.torque;
    status_.saturated_mask = 0;
    // The category-1 hold runs its time, then removes the torque if the cause persists (and
    // goes on holding, checking every tick, while it does not).
    if (fault_holding()) {
      if (status_.fault_hold_left > 0u) {
        --status_.fault_hold_left;
      } else if (persisting_causes() != 0u) {
        status_.fault_torque_off = true;
      }
    }
    const bool producing = torque_enabled(status_.state) || fault_holding();
    produced_torque_ = producing;
    bool slewed = false;
    for (Eigen::Index j = 0; j < kN; ++j) {
      S t = S(0);
      if (producing) {
        t = tq.pd(j) + tq.feedforward(j);
        if (!(t == t)) {  // NaN never leaves the tick
          raise(Fault::kNonFinite);
          t = S(0);
        }
        const S lim = config_.torque_limit_Nm(j);
        if (t > lim) {
          t = lim;
          status_.saturated_mask = static_cast<std::uint8_t>(status_.saturated_mask | (1u << j));
        } else if (t < -lim) {
          t = -lim;
          status_.saturated_mask = static_cast<std::uint8_t>(status_.saturated_mask | (1u << j));
        }
      }
      // Slew: no command steps by more than the rate limit, not even a torque removal.
      const S prev = tq.command(j);
      const S rate = config_.torque_rate_limit_Nm_per_tick(j);
      if (t > prev + rate) {
        t = prev + rate;
        slewed = true;
      } else if (t < prev - rate) {
        t = prev - rate;
        slewed = true;
      }
      tq.command(j) = t;
    }
    if (status_.saturated_mask != 0u && producing)
      ++status_.saturated_ticks;
    if (slewed)
      ++status_.rate_limited_ticks;
    // The power stage stays on while the command ramps down, except for a category-0 fault,
    // which removes the torque at once (the drive's safe torque off).
    bool ramping = false;
    for (Eigen::Index j = 0; j < kN; ++j)
      ramping = ramping || tq.command(j) != S(0);
    const bool cat0 = status_.state == State::kFault && status_.fault_torque_off &&
                      (status_.faults & (bits(Fault::kEncoderInvalid) | bits(Fault::kNonFinite)));
    output_.power_stage_on = (producing || ramping) && !cat0;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const auto i = static_cast<Eigen::Index>(j);
      const S motor = gear_[j].divide(tq.command(i));
      output_.motor_torque_Nm[j] = config_.direction[j] < 0 ? -motor : motor;
    }
  }

  // Constants converted once: a fixed-point S built from a double at run time costs a
  // soft-float conversion on a core without FPU.
  const traj::Q28Rate<S> per_tick_ = traj::q28_rate<S>(1.0 / kTick_s);  // Q3.28 step -> rad/s
  const math::Factor<S> half_T_{0.5 * kTick_s};
  const math::Factor<S> half_T2_over_2_{0.125 * kTick_s * kTick_s};
  const S half_ = S(0.5);
  ControllerConfig<S> config_;
  Feedforward<S> feedforward_;
  ReferenceStage<S> reference_;
  std::array<EncoderCalibration, kNumJoints> calibration_{};
  std::array<math::Divisor<S>, kNumJoints> gear_{};  // joint -> motor torque
  std::array<JointEncoder, kNumJoints> encoder_{};
  Eigen::Matrix<std::int64_t, static_cast<int>(kNumJoints), 1> q_q28_ =
      Eigen::Matrix<std::int64_t, static_cast<int>(kNumJoints), 1>::Zero();
  Eigen::Matrix<std::int64_t, static_cast<int>(kNumJoints), 1> ref_q28_ =
      Eigen::Matrix<std::int64_t, static_cast<int>(kNumJoints), 1>::Zero();
  Eigen::Matrix<std::int64_t, static_cast<int>(kNumJoints), 1> hold_q28_ =
      Eigen::Matrix<std::int64_t, static_cast<int>(kNumJoints), 1>::Zero();
  Eigen::Matrix<std::int64_t, static_cast<int>(kNumJoints), 1> prev_error_q28_ =
      Eigen::Matrix<std::int64_t, static_cast<int>(kNumJoints), 1>::Zero();
  JointVec<S> qd_meas_ = JointVec<S>::Zero();
  JointVec<S> qd_ref_ = JointVec<S>::Zero();
  JointVec<S> qdd_ref_ = JointVec<S>::Zero();
  JointVec<S> prev_qdd_ref_ = JointVec<S>::Zero();
  // Where the last tick evaluated its feedforward and how it weighted G and the motion terms
  // (feedforward_terms() splits it there).
  JointVec<S> ff_q_ = JointVec<S>::Zero();
  JointVec<S> ff_qd_ = JointVec<S>::Zero();
  JointVec<S> ff_qdd_ = JointVec<S>::Zero();
  S ff_weight_gravity_ = S(0);
  S ff_weight_motion_ = S(0);
  bool encoders_ok_ = false;
  bool outside_position_limits_ = false;
  bool drive_fault_now_ = false;
  Eigen::Matrix<std::int64_t, static_cast<int>(kNumJoints), 1> fault_hold_q28_ =
      Eigen::Matrix<std::int64_t, static_cast<int>(kNumJoints), 1>::Zero();
  std::array<std::uint32_t, kNumJoints> glitch_run_{};
  std::array<std::uint32_t, kNumJoints> since_accepted_{};  // coasted ticks per joint
  std::array<bool, kNumJoints> speed_unknown_{};  // re-referenced after a gap, no speed yet
  std::array<bool, kNumJoints> feedback_gap_{};   // coasted for missing feedback since accepted
  std::array<std::int64_t, kNumJoints> accepted_q28_{};  // angle at the last accepted reading
  std::array<std::uint32_t, kNumJoints> zero_run_{};
  std::array<std::int32_t, kNumJoints> moving_step_{};
  bool produced_torque_ = false;  // the last tick's output: torque of the control law or hold
  bool first_read_done_ = false;
  Method method_from_ = Method::kGravity;
  std::uint32_t blend_left_ = 0;
  // Load data (payload on link 6).
  bool has_load_data_ = false;
  robot::InertialParams arm_link6_{};
  robot::Payload payload_;
  robot::LinkConstants<S> pending_link6_{};
  robot::Payload pending_payload_;
  std::atomic<bool> payload_pending_{false};
  ControllerStatus<S> status_;
  TickOutput<S> output_;
};

}  // namespace ffdrive::control
