#pragma once
// Controller configuration, status and telemetry: separate structs, each described once, so
// parameter files, CAN registers and logs share one definition.

#include <array>
#include <cstdint>

#include "ffdrive/control/faults.hpp"
#include "ffdrive/control/state_machine.hpp"
#include "ffdrive/traj/angle_q28.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::control {

// The three control laws of the paper.
enum class Method : std::uint8_t {
  kPd,        // eq. 1:      τ = Kp e + Kd ė
  kGravity,   // eq. 11–12:  τ = G(q*) + Kp e + Kd ė
  kComplete,  // eq. 16–17:  τ = M(q*)q̈* + C(q*, q̇*)q̇* + G(q*) + F(q̇*) + Kp e + Kd ė
};
inline constexpr int kNumMethods = 3;

constexpr const char* to_string(Method m) {
  switch (m) {
    case Method::kPd:
      return "pd";
    case Method::kGravity:
      return "gravity";
    case Method::kComplete:
      return "complete";
  }
  return "?";
}

template <typename S>
struct Gains {
  JointVec<S> kp_Nm_per_rad = JointVec<S>::Zero();
  JointVec<S> kd_Nms_per_rad = JointVec<S>::Zero();
};

// What the PD gains may be (control::gain_bounds, docs/architecture.md "Gain bounds"): above
// the maxima the elastic joint rings or the sampled derivative goes unstable; below the minimum
// Kp the arm is not held. All zero by default: a configuration not built from the robot
// description (make_config) accepts no gains and enables no torque.
template <typename S>
struct GainBounds {
  JointVec<S> kp_max_Nm_per_rad = JointVec<S>::Zero();
  JointVec<S> kd_max_Nms_per_rad = JointVec<S>::Zero();
  // Kp at most Kd / kd_per_kp_min_s as well: the sampled loop needs that much damping.
  S kd_per_kp_min_s = S(0);
  JointVec<S> kp_min_Nm_per_rad = JointVec<S>::Zero();  // while torque is on
};

// Limits every queued point is checked against (Q3.28).
struct ReferenceLimits {
  traj::JointVecQ28 q_min_q28 = traj::JointVecQ28::Constant(-INT32_MAX);
  traj::JointVecQ28 q_max_q28 = traj::JointVecQ28::Constant(INT32_MAX);
  traj::JointVecQ28 max_step_q28 = traj::JointVecQ28::Constant(INT32_MAX);  // qd_max·T
};

template <typename S>
struct ControllerConfig {
  Gains<S> gains;
  // set_gains() refuses gains beyond these, set_gains() while holding and enable() a Kp below
  // the minimum (Refusal::kGainAboveBound, kGainBelowMinimum).
  GainBounds<S> gain_bounds;
  Method method = Method::kGravity;
  // Encoders: counts per motor revolution × gear ratio, zero position and sense per joint.
  std::array<double, kNumJoints> counts_per_joint_rev{};
  std::array<std::int64_t, kNumJoints> zero_counts{};
  std::array<std::int32_t, kNumJoints> direction{1, 1, 1, 1, 1, 1};
  JointVec<S> gear_ratio = JointVec<S>::Ones();
  // Joint-side torque limit = motor peak torque × gear ratio. Saturation is counted.
  JointVec<S> torque_limit_Nm = JointVec<S>::Zero();
  // Every queued point is checked against these before it can become a setpoint.
  ReferenceLimits reference_limits;
  // Following-error bound per joint; above it the controller latches kFollowingError.
  JointVec<S> max_following_error_rad = JointVec<S>::Constant(S(0.2));
  // Start is refused when the first queued point is farther than this from the held point.
  S start_tolerance_rad = S(1e-3);
  // Evaluate the feedforward at the middle of the tick the torque is held for (see
  // Controller::compute_feedforward); false gives the paper's plain q*(t_k).
  bool feedforward_half_tick_lead = true;
  // A method switch blends the feedforward over this many ticks (no torque step).
  std::uint32_t method_blend_ticks = 200;
  // A stop ramps the path speed from 1 to 0 over this many ticks (controlled deceleration).
  std::uint32_t stop_ramp_ticks = 150;
  // Tick budget in cycles of the HAL's counter; a longer tick is a counted overrun.
  std::uint32_t tick_budget_cycles = 500'000;

  // ---- Safety (docs/reliability.md) ----
  // Ticks without fresh feedback the controller coasts through (constant speed) before it
  // latches kWatchdog. 20 ms: 20 lost SYNC cycles in a row is a dead link, not noise.
  std::uint32_t watchdog_ticks = 20;
  // Category 1 reaction: hold the latched position with G(q) + PD on the measured state for this
  // long, then remove the torque if the cause is still present.
  std::uint32_t fault_hold_ticks = 500;
  // Measured position outside Table 1 widened by this margin latches kPositionLimit.
  JointVec<S> q_min_rad = JointVec<S>::Constant(S(-7.9));
  JointVec<S> q_max_rad = JointVec<S>::Constant(S(7.9));
  JointVec<S> position_margin_rad = JointVec<S>::Constant(S(0.035));  // 2°
  // Measured speed above this latches kVelocityLimit (the drive's limit with 20 % margin).
  JointVec<S> max_velocity_rad_s = JointVec<S>::Constant(S(100));
  // Largest change of a joint's torque command in one tick; steeper changes are slewed and
  // counted. A quarter of the peak: full torque to zero in four ticks (make_config). The default
  // slews nothing (3e4 N·m per tick: above any torque limit, and inside every scalar's range).
  JointVec<S> torque_rate_limit_Nm_per_tick = JointVec<S>::Constant(S(30000));
  // Encoder plausibility. A reading whose step differs from the last accepted step by more than
  // this many counts (four times the planning acceleration limit over one tick, plus
  // quantisation: a drive holding a stale torque through a lost frame can exceed qdd_max) is
  // a glitch: rejected and coasted over; two in a row latch kEncoderInvalid.
  std::array<std::int32_t, kNumJoints> max_step_change_counts{};
  // An encoder that repeats its value for `stuck_ticks` ticks right after a step of
  // `stuck_velocity_rad_s` or more, while the controller produces torque, is stuck
  // (kEncoderInvalid). Without torque the brakes may stop the joint dead.
  S stuck_velocity_rad_s = S(0.05);
  std::uint32_t stuck_ticks = 2;
};

// Torque of one tick, feedback and feedforward apart (joint side, N·m).
template <typename S>
struct TorqueBreakdown {
  JointVec<S> pd = JointVec<S>::Zero();
  // The feedforward the tick applied: none (pd), G(q*) (gravity, and the category-1 hold's G(q)),
  // M q̈* + C q̇* + G + F in one RNEA chain (complete), or both laws blended.
  JointVec<S> feedforward = JointVec<S>::Zero();
  JointVec<S> command = JointVec<S>::Zero();  // after saturation
};

// The feedforward's four terms of eq. 16 apart, each weighted as the tick applied it
// (Controller::feedforward_terms, for logs and telemetry: computed outside the tick).
template <typename S>
struct FeedforwardTerms {
  JointVec<S> gravity = JointVec<S>::Zero();   // G(q*)
  JointVec<S> inertial = JointVec<S>::Zero();  // M(q*) q̈*, armature included
  JointVec<S> coriolis = JointVec<S>::Zero();  // C(q*, q̇*) q̇*
  JointVec<S> friction = JointVec<S>::Zero();  // F(q̇*)
};

enum class Stage : std::uint8_t { kEncoders, kReference, kFeedforward, kFeedback, kOutput };
inline constexpr int kNumStages = 5;

struct StageTimers {
  std::array<std::uint32_t, kNumStages> last_cycles{};
  std::array<std::uint32_t, kNumStages> max_cycles{};
  std::uint32_t tick_last_cycles = 0;
  std::uint32_t tick_max_cycles = 0;
  std::uint32_t overruns = 0;
};

template <typename S>
struct ControllerStatus {
  std::uint32_t tick = 0;
  State state = State::kBoot;
  Method method = Method::kGravity;
  std::uint32_t faults = 0;         // active latched causes (bits of Fault)
  std::uint32_t fault_history = 0;  // every cause seen since boot
  Refusal last_refusal = Refusal::kNone;
  std::uint32_t refused_commands = 0;
  // Reference actually tracked this tick (the point queued two ticks earlier: the 2-tick
  // lookahead of traj/diff_window.hpp).
  JointVec<S> q_ref_rad = JointVec<S>::Zero();
  JointVec<S> qd_ref_rad_s = JointVec<S>::Zero();
  JointVec<S> qdd_ref_rad_s2 = JointVec<S>::Zero();
  JointVec<S> q_rad = JointVec<S>::Zero();  // measured, from the motor encoders
  JointVec<S> qd_rad_s = JointVec<S>::Zero();
  JointVec<S> error_rad = JointVec<S>::Zero();  // q* − q
  TorqueBreakdown<S> torque;
  std::uint8_t saturated_mask = 0;  // bit j: joint j hit its torque limit this tick
  std::uint32_t saturated_ticks = 0;
  std::uint32_t reference_index = 0;  // points consumed from the queue in this trajectory
  // Safety counters.
  std::uint32_t stale_ticks = 0;         // consecutive ticks without fresh feedback
  std::uint32_t max_stale_ticks = 0;     // the longest such run since boot
  std::uint32_t encoder_glitches = 0;    // readings rejected as implausible
  std::uint32_t rate_limited_ticks = 0;  // ticks in which a torque command was slewed
  std::uint32_t fault_hold_left = 0;     // ticks of the category-1 hold still to run
  bool fault_torque_off = false;         // the fault reaction has removed the torque
  std::uint32_t payload_changes = 0;     // payload changes applied (Controller::set_payload)
  StageTimers timers;
};

}  // namespace ffdrive::control
