#pragma once
// Single-producer / single-consumer lock-free ring buffer: the hand-over between the planner or
// the CAN receiver (producer, outside the tick) and the 1 ms tick (consumer), without a mutex
// or any other lock the tick could wait on. Capacity is a compile-time constant and the storage
// lives inside the object: no heap. A push on a full ring and a pop on an empty ring fail and
// say so; nothing is ever overwritten.
//
// Indices are free-running 32-bit counters (unsigned wrap is well defined); the slot is the
// counter modulo N, so N must divide 2^32, i.e. be a power of two. Only the producer writes
// head_, only the consumer writes tail_. The producer publishes a slot with a release store of
// head_ after writing it, the consumer acquires head_ before reading it (and symmetrically for
// tail_), so a slot is never read before it is complete nor rewritten before it is read.

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

namespace ffdrive::traj {

enum class RingStatus : std::uint8_t {
  kOk,
  kFull,   // push refused: the consumer has not freed a slot; the item was NOT stored
  kEmpty,  // pop refused: nothing queued; the output was NOT written
};

template <typename T, std::size_t N>
class SpscRing {
  static_assert(N >= 2 && (N & (N - 1)) == 0, "capacity must be a power of two");
  static_assert(N <= (std::size_t{1} << 31), "capacity must fit the 32-bit counters");
  // ARMv7-M and x86-64 both give lock-free 32-bit atomics; an ISR must never take a lock.
  static_assert(std::atomic<std::uint32_t>::is_always_lock_free);

 public:
  static constexpr std::size_t kCapacity = N;

  SpscRing() = default;
  // Starts both counters at `start_index`: lets a test run the ring through the 2^32 wrap.
  explicit SpscRing(std::uint32_t start_index) : head_(start_index), tail_(start_index) {}
  SpscRing(const SpscRing&) = delete;
  SpscRing& operator=(const SpscRing&) = delete;

  // Producer side only.
  RingStatus push(const T& item) {
    const std::uint32_t head = head_.load(std::memory_order_relaxed);
    const std::uint32_t tail = tail_.load(std::memory_order_acquire);
    if (head - tail >= static_cast<std::uint32_t>(N)) {
      return RingStatus::kFull;
    }
    slots_[head & kMask] = item;
    head_.store(head + 1u, std::memory_order_release);
    return RingStatus::kOk;
  }

  // Consumer side only.
  RingStatus pop(T& out) {
    const std::uint32_t tail = tail_.load(std::memory_order_relaxed);
    const std::uint32_t head = head_.load(std::memory_order_acquire);
    if (head == tail) {
      return RingStatus::kEmpty;
    }
    out = slots_[tail & kMask];
    tail_.store(tail + 1u, std::memory_order_release);
    return RingStatus::kOk;
  }

  // Either side; exact from the owner's side, a snapshot from the other.
  std::size_t size() const {
    const std::uint32_t head = head_.load(std::memory_order_acquire);
    const std::uint32_t tail = tail_.load(std::memory_order_acquire);
    return static_cast<std::size_t>(head - tail);
  }
  bool empty() const { return size() == 0; }
  std::size_t free_slots() const { return N - size(); }

 private:
  static constexpr std::uint32_t kMask = static_cast<std::uint32_t>(N - 1);

  // Separate cache lines on the host keep the two sides from false sharing; on the MCU there
  // is no cache and this only costs a few bytes.
  alignas(64) std::atomic<std::uint32_t> head_{0};  // next slot to write (producer)
  alignas(64) std::atomic<std::uint32_t> tail_{0};  // next slot to read (consumer)
  std::array<T, N> slots_{};
};

}  // namespace ffdrive::traj
