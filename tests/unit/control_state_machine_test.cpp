// Every (state, event) pair of the transition table, one by one.
#include <gtest/gtest.h>

#include "ffdrive/control/state_machine.hpp"

using namespace ffdrive::control;

namespace {

constexpr State kAllStates[] = {State::kBoot,     State::kDisabled, State::kHolding,
                                State::kTracking, State::kStopping, State::kFault};
constexpr Event kAllEvents[] = {
    Event::kCmdEnable,     Event::kCmdDisable,     Event::kCmdStart,      Event::kCmdStop,
    Event::kCmdSetMethod,  Event::kCmdSetGains,    Event::kCmdClearFault, Event::kCmdSetPayload,
    Event::kEncodersValid, Event::kTrajectoryDone, Event::kStopDone,      Event::kFaultDetected};
static_assert(sizeof(kAllStates) / sizeof(kAllStates[0]) == kNumStates);
static_assert(sizeof(kAllEvents) / sizeof(kAllEvents[0]) == kNumEvents);

struct Row {
  State from;
  Event event;
  State to;  // the state after an accepted event
};

// The accepted transitions; every pair not listed must be refused with kWrongState and keep
// the state.
constexpr Row kAccepted[] = {
    {State::kDisabled, Event::kCmdEnable, State::kHolding},
    {State::kHolding, Event::kCmdDisable, State::kDisabled},
    {State::kTracking, Event::kCmdDisable, State::kDisabled},
    {State::kStopping, Event::kCmdDisable, State::kDisabled},
    {State::kHolding, Event::kCmdStart, State::kTracking},
    {State::kTracking, Event::kCmdStop, State::kStopping},
    {State::kDisabled, Event::kCmdSetMethod, State::kDisabled},
    {State::kHolding, Event::kCmdSetMethod, State::kHolding},
    {State::kDisabled, Event::kCmdSetGains, State::kDisabled},
    {State::kHolding, Event::kCmdSetGains, State::kHolding},
    {State::kFault, Event::kCmdClearFault, State::kDisabled},
    // New load data everywhere but on a path (tracking, stopping).
    {State::kBoot, Event::kCmdSetPayload, State::kBoot},
    {State::kDisabled, Event::kCmdSetPayload, State::kDisabled},
    {State::kHolding, Event::kCmdSetPayload, State::kHolding},
    {State::kFault, Event::kCmdSetPayload, State::kFault},
    {State::kBoot, Event::kEncodersValid, State::kDisabled},
    {State::kTracking, Event::kTrajectoryDone, State::kHolding},
    {State::kStopping, Event::kStopDone, State::kHolding},
    {State::kBoot, Event::kFaultDetected, State::kFault},
    {State::kDisabled, Event::kFaultDetected, State::kFault},
    {State::kHolding, Event::kFaultDetected, State::kFault},
    {State::kTracking, Event::kFaultDetected, State::kFault},
    {State::kStopping, Event::kFaultDetected, State::kFault},
    {State::kFault, Event::kFaultDetected, State::kFault},
};

const Row* find(State s, Event e) {
  for (const Row& r : kAccepted) {
    if (r.from == s && r.event == e)
      return &r;
  }
  return nullptr;
}

}  // namespace

TEST(StateMachine, EveryPairIsAcceptedOrRefusedAsTheTableSays) {
  int accepted = 0;
  for (State s : kAllStates) {
    for (Event e : kAllEvents) {
      const Transition t = transition(s, e);
      const Row* row = find(s, e);
      SCOPED_TRACE(std::string(to_string(s)) + " event " + std::to_string(static_cast<int>(e)));
      if (row != nullptr) {
        EXPECT_EQ(t.refusal, Refusal::kNone);
        EXPECT_EQ(t.next, row->to);
        ++accepted;
      } else {
        EXPECT_EQ(t.refusal, Refusal::kWrongState);
        EXPECT_EQ(t.next, s);
      }
    }
  }
  EXPECT_EQ(accepted, static_cast<int>(sizeof(kAccepted) / sizeof(kAccepted[0])));
}

TEST(StateMachine, TorqueOnlyInEnabledStates) {
  EXPECT_FALSE(torque_enabled(State::kBoot));
  EXPECT_FALSE(torque_enabled(State::kDisabled));
  EXPECT_TRUE(torque_enabled(State::kHolding));
  EXPECT_TRUE(torque_enabled(State::kTracking));
  EXPECT_TRUE(torque_enabled(State::kStopping));
  EXPECT_FALSE(torque_enabled(State::kFault));
}

TEST(StateMachine, CommandsAndInternalEventsAreTold) {
  int commands = 0;
  for (Event e : kAllEvents)
    commands += is_command(e) ? 1 : 0;
  EXPECT_EQ(commands, 8);
  EXPECT_FALSE(is_command(Event::kFaultDetected));
  EXPECT_TRUE(is_command(Event::kCmdClearFault));
}

// Compile-time: the table is constexpr and usable in static checks.
static_assert(transition(State::kDisabled, Event::kCmdEnable).next == State::kHolding);
static_assert(transition(State::kFault, Event::kCmdDisable).refusal == Refusal::kWrongState);
