#pragma once
// The drive state machine (CiA 402 in spirit): an explicit enable, a fault that latches until
// a clear command once its cause is gone. `transition` is pure and total: every (state, event)
// pair is answered in one exhaustive switch, so adding a state or an event without deciding
// what it does is a compile error (-Werror=switch, no default).

#include <cstdint>

namespace ffdrive::control {

enum class State : std::uint8_t {
  kBoot,      // encoders not yet read; torque off
  kDisabled,  // power stage off, torque zero
  kHolding,   // enabled, holding a fixed reference (q̇* = q̈* = 0)
  kTracking,  // following the queued trajectory
  kStopping,  // controlled deceleration along the path, then holding
  kFault,     // latched fault; reaction per fault code; clear by command once the cause is gone
};
inline constexpr int kNumStates = 6;

enum class Event : std::uint8_t {
  // Commands (from the host or the bus).
  kCmdEnable,
  kCmdDisable,
  kCmdStart,      // start the queued trajectory
  kCmdStop,       // controlled stop along the path
  kCmdSetMethod,  // pd / gravity / complete
  kCmdSetGains,
  kCmdClearFault,
  kCmdSetPayload,  // load data: the controller's payload
  // Internal events raised by the tick.
  kEncodersValid,   // first plausible encoder reading
  kTrajectoryDone,  // the last queued point has been reached
  kStopDone,        // the stop ramp has reached zero speed
  kFaultDetected,   // any latched fault condition
};
inline constexpr int kNumEvents = 12;

// Why a command was refused; kNone means accepted.
enum class Refusal : std::uint8_t {
  kNone,
  kWrongState,    // the command is not legal in the current state
  kNoTrajectory,  // start with an empty queue
  kStartTooFar,   // the first queued point is not where the arm is held
  kCauseActive,   // clear-fault while the fault's cause is still present
  kBadArgument,   // out-of-range or non-finite argument
  kNotInternal,   // an internal event offered as a command
  // Payload changes (Controller::set_payload): the load data a controller refuses.
  kNoLoadData,                 // the model was given without load data (payload lumped in)
  kPayloadPending,             // the last payload change has not reached its tick yet
  kPayloadMass,                // mass outside 0..10 kg
  kPayloadCom,                 // centre of mass more than 0.3 m from the flange
  kPayloadInertia,             // inertia not symmetric, out of range or not semi-definite
  kPayloadTriangle,            // principal moments break the triangle inequality
  kPayloadInertiaWithoutMass,  // zero mass with a non-zero inertia
  // PD gains (Controller::set_gains, enable): bounds from the drive
  // (ControllerConfig::gain_bounds).
  kGainAboveBound,    // Kp or Kd above what the elastic joint and the sampled loop stand
  kGainBelowMinimum,  // Kp below the minimum that holds the arm, with torque on
};
inline constexpr Refusal kLastRefusal = Refusal::kGainBelowMinimum;

struct Transition {
  State next;
  Refusal refusal;  // kNone: the event is taken (next may equal the current state)
};

constexpr Transition accept(State s) {
  return {s, Refusal::kNone};
}
constexpr Transition refuse(State s) {
  return {s, Refusal::kWrongState};
}

// The transition table. Conditions that need data (queue not empty, cause gone) are checked by
// the controller before it offers the event; this function only knows states.
constexpr Transition transition(State s, Event e) {
  switch (e) {
    case Event::kCmdEnable:
      return s == State::kDisabled ? accept(State::kHolding) : refuse(s);
    case Event::kCmdDisable:
      switch (s) {
        case State::kHolding:
        case State::kTracking:
        case State::kStopping:
          return accept(State::kDisabled);
        case State::kBoot:
        case State::kDisabled:
        case State::kFault:  // a fault is left only by clear-fault
          return refuse(s);
      }
      break;
    case Event::kCmdStart:
      return s == State::kHolding ? accept(State::kTracking) : refuse(s);
    case Event::kCmdStop:
      return s == State::kTracking ? accept(State::kStopping) : refuse(s);
    case Event::kCmdSetMethod:
    case Event::kCmdSetGains:
      // Only while not moving along a path: a change mid-path would step the torque.
      return (s == State::kDisabled || s == State::kHolding) ? accept(s) : refuse(s);
    case Event::kCmdClearFault:
      return s == State::kFault ? accept(State::kDisabled) : refuse(s);
    case Event::kCmdSetPayload:
      // Never while moving along a path or stopping on it (the model of a motion stays one
      // model); in boot, disabled, holding and fault the change lands at the next tick.
      switch (s) {
        case State::kBoot:
        case State::kDisabled:
        case State::kHolding:
        case State::kFault:
          return accept(s);
        case State::kTracking:
        case State::kStopping:
          return refuse(s);
      }
      break;
    case Event::kEncodersValid:
      return s == State::kBoot ? accept(State::kDisabled) : refuse(s);
    case Event::kTrajectoryDone:
      return s == State::kTracking ? accept(State::kHolding) : refuse(s);
    case Event::kStopDone:
      return s == State::kStopping ? accept(State::kHolding) : refuse(s);
    case Event::kFaultDetected:
      return accept(State::kFault);
  }
  return refuse(s);  // unreachable for valid enum values
}

constexpr bool is_command(Event e) {
  switch (e) {
    case Event::kCmdEnable:
    case Event::kCmdDisable:
    case Event::kCmdStart:
    case Event::kCmdStop:
    case Event::kCmdSetMethod:
    case Event::kCmdSetGains:
    case Event::kCmdClearFault:
    case Event::kCmdSetPayload:
      return true;
    case Event::kEncodersValid:
    case Event::kTrajectoryDone:
    case Event::kStopDone:
    case Event::kFaultDetected:
      return false;
  }
  return false;
}

// Torque is applied (power stage on) in these states.
constexpr bool torque_enabled(State s) {
  switch (s) {
    case State::kHolding:
    case State::kTracking:
    case State::kStopping:
      return true;
    case State::kBoot:
    case State::kDisabled:
    case State::kFault:
      return false;
  }
  return false;
}

constexpr const char* to_string(State s) {
  switch (s) {
    case State::kBoot:
      return "boot";
    case State::kDisabled:
      return "disabled";
    case State::kHolding:
      return "holding";
    case State::kTracking:
      return "tracking";
    case State::kStopping:
      return "stopping";
    case State::kFault:
      return "fault";
  }
  return "?";
}

constexpr const char* to_string(Refusal r) {
  switch (r) {
    case Refusal::kNone:
      return "accepted";
    case Refusal::kWrongState:
      return "wrong state";
    case Refusal::kNoTrajectory:
      return "no trajectory queued";
    case Refusal::kStartTooFar:
      return "first point too far from the held position";
    case Refusal::kCauseActive:
      return "fault cause still present";
    case Refusal::kBadArgument:
      return "bad argument";
    case Refusal::kNotInternal:
      return "internal event offered as a command";
    case Refusal::kNoLoadData:
      return "controller has no load data (payload lumped into its model)";
    case Refusal::kPayloadPending:
      return "previous payload change not yet applied";
    case Refusal::kPayloadMass:
      return "payload mass outside 0..10 kg";
    case Refusal::kPayloadCom:
      return "payload centre of mass more than 0.3 m from the flange";
    case Refusal::kPayloadInertia:
      return "payload inertia not symmetric positive semi-definite (or above 1 kg m^2)";
    case Refusal::kPayloadTriangle:
      return "payload principal moments break the triangle inequality";
    case Refusal::kPayloadInertiaWithoutMass:
      return "payload inertia without mass";
    case Refusal::kGainAboveBound:
      return "gain above the joint's bound (gear resonance, sampled derivative)";
    case Refusal::kGainBelowMinimum:
      return "proportional gain below the minimum that holds the arm (torque on)";
  }
  return "?";
}

}  // namespace ffdrive::control
