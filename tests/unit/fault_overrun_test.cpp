// docs/reliability.md, row "tick overrun" (counted timing fault, stage timers with a running
// maximum): a cycle counter that the test advances per stage makes chosen ticks overrun their
// budget. Each overrun is counted and kept in fault_history (category 2: the arm keeps being
// held, no latch), the per-stage and whole-tick maxima follow, and the counter may wrap
// mid-tick.
#include <gtest/gtest.h>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/sim/rigid_plant.hpp"

using namespace ffdrive;

namespace {

// Every read advances by `step` cycles; the feedforward stage (third read) by `ff_step`.
struct StepClock {
  std::uint32_t now = 0;
  std::uint32_t step = 1000;
  std::uint32_t ff_step = 1000;
  int reads = 0;
  std::uint32_t cycle_count() {
    const int stage = reads++ % 6;  // t0, then one lap per stage
    now += stage == 3 ? ff_step : step;
    return now;
  }
};

}  // namespace

TEST(FaultOverrun, OverrunsAreCountedNotLatchedAndMaximaFollow) {
  const robot::Description& desc = robot::nominal();
  JointVec<double> q;
  q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  const auto model = robot::make_rnea_model<double>(desc);
  auto cfg = control::make_config<double>(desc, control::place_gains<double>(desc, q),
                                          control::Method::kGravity);
  cfg.tick_budget_cycles = 10'000;
  control::Controller<double> ctrl(cfg, model);
  sim::RigidPlant plant(desc, 1);
  plant.reset(q);
  control::TickInput in;
  in.encoder_raw = plant.encoder_raw();
  StepClock clock;
  clock.now = 0xFFFFFFFFu - 20'000u;  // the counter wraps during the run
  ctrl.tick(in, clock);
  ASSERT_EQ(ctrl.enable(), control::Refusal::kNone);
  std::uint32_t expected_overruns = 0;
  for (std::uint32_t k = 1; k <= 1000; ++k) {
    in.tick = k;
    // Every 100th tick the feedforward takes 20 000 cycles: 24 000 in all, over the budget.
    clock.ff_step = (k % 100 == 0) ? 20'000u : 1000u;
    if (k % 100 == 0)
      ++expected_overruns;
    ctrl.tick(in, clock);
    ASSERT_EQ(ctrl.state(), control::State::kHolding) << "an overrun does not stop the arm";
  }
  const auto& tm = ctrl.status().timers;
  EXPECT_EQ(tm.overruns, expected_overruns);
  EXPECT_EQ(tm.tick_max_cycles, 24'000u);
  EXPECT_EQ(tm.max_cycles[static_cast<std::size_t>(control::Stage::kFeedforward)], 20'000u);
  EXPECT_EQ(tm.max_cycles[static_cast<std::size_t>(control::Stage::kEncoders)], 1000u);
  EXPECT_EQ(tm.tick_last_cycles, 24'000u);  // tick 1000 was one of them
  EXPECT_NE(ctrl.status().fault_history & control::bits(control::Fault::kTickOverrun), 0u);
  EXPECT_EQ(ctrl.status().faults & control::bits(control::Fault::kTickOverrun), 0u)
      << "counted, not latched";
  std::printf("overruns %u of 1000 ticks, max tick %u cycles (budget %u)\n", tm.overruns,
              tm.tick_max_cycles, cfg.tick_budget_cycles);
}
