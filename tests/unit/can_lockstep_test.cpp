// The host loops' answer and idle timeouts (sim::PeerTimeout): a silent peer times out after
// the full timeout of waiting, a clock that jumps (the machine paused and resumed) does not
// expire it in one step; and the TSC clock they read runs at the rate of CLOCK_MONOTONIC.
#include <gtest/gtest.h>

#include <time.h>

#include <cstdint>

#include "ffdrive/sim/can_lockstep.hpp"

using ffdrive::sim::PeerTimeout;

namespace {

constexpr std::uint64_t kMs = 1'000'000ull;
constexpr std::uint64_t kS = 1'000'000'000ull;

TEST(PeerTimeout, SilentPeerExpiresAfterTheTimeoutOfWaiting) {
  PeerTimeout t(5 * kS, 250 * kMs);
  std::uint64_t now = 1000 * kS;
  t.restart(now);
  // 100 ms waits, as the lockstep loop takes them: 49 of them are 4.9 s, not yet.
  for (int i = 0; i < 49; ++i) {
    now += 100 * kMs;
    ASSERT_FALSE(t.expired(now)) << "after " << (i + 1) << " waits";
  }
  EXPECT_EQ(t.remaining_ns(), 100 * kMs);
  now += 100 * kMs;
  EXPECT_TRUE(t.expired(now));
  EXPECT_EQ(t.waited_ns(), 5 * kS);
  EXPECT_EQ(t.remaining_ns(), 0u);
}

TEST(PeerTimeout, AJumpOfTheClockCountsOneStepOnly) {
  PeerTimeout t(5 * kS, 250 * kMs);
  std::uint64_t now = 7 * kS;
  t.restart(now);
  now += 65 * kS;  // the machine stopped for 65 s between two reads
  EXPECT_FALSE(t.expired(now));
  EXPECT_EQ(t.waited_ns(), 250 * kMs);
  // Waiting goes on counting in full: 250 ms + 47 waits of 100 ms = 4.95 s, one more expires it.
  for (int i = 0; i < 47; ++i) {
    now += 100 * kMs;
    ASSERT_FALSE(t.expired(now)) << "after " << (i + 1) << " waits";
  }
  now += 100 * kMs;
  EXPECT_TRUE(t.expired(now));
}

TEST(PeerTimeout, RestartOnAFrameStartsTheWaitAgain) {
  PeerTimeout t(3 * kS, 500 * kMs);
  std::uint64_t now = 0;
  t.restart(now);
  for (int i = 0; i < 29; ++i)
    ASSERT_FALSE(t.expired(now += 100 * kMs));
  t.restart(now);  // a frame came
  EXPECT_EQ(t.waited_ns(), 0u);
  EXPECT_FALSE(t.expired(now += 2900 * kMs));  // one long step counts 500 ms
  EXPECT_EQ(t.waited_ns(), 500 * kMs);
}

TEST(PeerTimeout, AClockGoingBackCountsNothing) {
  PeerTimeout t(1 * kS, 250 * kMs);
  t.restart(10 * kS);
  EXPECT_FALSE(t.expired(9 * kS));
  EXPECT_EQ(t.waited_ns(), 0u);
}

// The TSC clock against CLOCK_MONOTONIC over 200 ms: within 1 % (a scale read across a
// preemption would be off by the preemption over the 50 ms calibration).
TEST(FastClock, RunsAtTheRateOfTheMonotonicClock) {
  ffdrive::sim::fast_ns();  // calibrates
  const std::uint64_t m0 = ffdrive::sim::monotonic_ns(), f0 = ffdrive::sim::fast_ns();
  timespec nap{0, 200'000'000};
  nanosleep(&nap, nullptr);
  const std::uint64_t m1 = ffdrive::sim::monotonic_ns(), f1 = ffdrive::sim::fast_ns();
  const double ratio = static_cast<double>(f1 - f0) / static_cast<double>(m1 - m0);
  EXPECT_NEAR(ratio, 1.0, 0.01);
}

}  // namespace
