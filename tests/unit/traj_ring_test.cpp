// SPSC ring buffer (firmware/include/ffdrive/traj/spsc_ring.hpp): full and empty reported,
// nothing overwritten, nothing lost or duplicated between two threads.

#include <gtest/gtest.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <thread>

#include "ffdrive/traj/spsc_ring.hpp"

namespace {

using ffdrive::traj::RingStatus;
using ffdrive::traj::SpscRing;

TEST(TrajRing, OverflowIsRefusedAndNothingIsOverwritten) {
  SpscRing<int, 8> r;
  for (int i = 0; i < 8; ++i) {
    ASSERT_EQ(r.push(i), RingStatus::kOk);
  }
  EXPECT_EQ(r.size(), 8u);
  EXPECT_EQ(r.push(99), RingStatus::kFull);
  EXPECT_EQ(r.push(100), RingStatus::kFull);
  EXPECT_EQ(r.size(), 8u);
  for (int i = 0; i < 8; ++i) {
    int v = -1;
    ASSERT_EQ(r.pop(v), RingStatus::kOk);
    EXPECT_EQ(v, i) << "the refused items must not have replaced any queued one";
  }
}

TEST(TrajRing, UnderflowIsRefusedAndLeavesTheOutputAlone) {
  SpscRing<int, 4> r;
  int v = 42;
  EXPECT_EQ(r.pop(v), RingStatus::kEmpty);
  EXPECT_EQ(v, 42);
  ASSERT_EQ(r.push(7), RingStatus::kOk);
  ASSERT_EQ(r.pop(v), RingStatus::kOk);
  EXPECT_EQ(v, 7);
  v = 5;
  EXPECT_EQ(r.pop(v), RingStatus::kEmpty);
  EXPECT_EQ(v, 5);
  EXPECT_TRUE(r.empty());
}

TEST(TrajRing, CountersWrapThrough32Bits) {
  SpscRing<std::uint32_t, 4> r(0xFFFFFFF0u);  // 16 pushes before the counters wrap
  std::uint32_t expect = 0;
  for (std::uint32_t i = 0; i < 100; ++i) {
    ASSERT_EQ(r.push(i), RingStatus::kOk);
    if (i % 3 == 2) {  // keep 1-3 items in flight, including a full ring
      while (!r.empty()) {
        std::uint32_t v = 0;
        ASSERT_EQ(r.pop(v), RingStatus::kOk);
        ASSERT_EQ(v, expect++);
      }
    }
    ASSERT_LE(r.size(), 4u);
  }
  for (int k = 0; k < 4 && r.size() < 4; ++k) {
    ASSERT_EQ(r.push(1000u + static_cast<std::uint32_t>(k)), RingStatus::kOk);
  }
  EXPECT_EQ(r.push(5000u), RingStatus::kFull);
}

TEST(TrajRing, TwoThreadStressLosesAndDuplicatesNothing) {
  constexpr std::uint64_t kItems = 1'000'000;
  auto ring = std::make_unique<SpscRing<std::uint64_t, 64>>();
  std::atomic<std::uint64_t> full_count{0};
  std::thread producer([&] {
    std::uint64_t full = 0;
    for (std::uint64_t i = 0; i < kItems;) {
      if (ring->push(i) == RingStatus::kOk) {
        ++i;
      } else {
        ++full;
        std::this_thread::yield();
      }
    }
    full_count = full;
  });
  std::uint64_t expect = 0, sum = 0, empty = 0, out_of_order = 0;
  while (expect < kItems) {
    std::uint64_t v = 0;
    if (ring->pop(v) == RingStatus::kOk) {
      if (v != expect) {
        ++out_of_order;
      }
      sum += v;
      ++expect;
    } else {
      ++empty;
      std::this_thread::yield();
    }
  }
  producer.join();
  EXPECT_EQ(out_of_order, 0u) << "every item arrives once, in order";
  EXPECT_EQ(sum, kItems * (kItems - 1) / 2);
  std::uint64_t v = 0;
  EXPECT_EQ(ring->pop(v), RingStatus::kEmpty) << "nothing extra";
  // Both refusal paths were taken under contention at least once in practice; report them.
  RecordProperty("full_refusals", static_cast<int>(full_count.load()));
  RecordProperty("empty_refusals", static_cast<int>(empty));
}

}  // namespace
