// Polling helpers of the lockstep loop (host only).
#include "ffdrive/sim/can_lockstep.hpp"

#include <poll.h>
#include <time.h>
#if defined(__x86_64__) || defined(__i386__)
#include <x86intrin.h>
#define FFDRIVE_HAVE_TSC 1
#endif

namespace ffdrive::sim {

std::uint64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000ull +
         static_cast<std::uint64_t>(ts.tv_nsec);
}

namespace {

struct TscScale {
  bool ok = false;
  std::uint64_t base_ns = 0, base_tsc = 0;
  double ns_per_tick = 0.0;
};

#ifdef FFDRIVE_HAVE_TSC
// One (CLOCK_MONOTONIC, TSC) pair: the clock read between two TSC reads, the tightest of 8
// tries. A pair read across a preemption (the process stopped between its two reads, common
// inside UML on loaded cores) would skew the scale by the stop over 50 ms: a 1 s stop makes
// the clock run 21 times fast, and every timeout judged by it fire early.
struct Pair {
  std::uint64_t ns = 0, tsc = 0, width = ~0ull;
};
Pair read_pair() {
  Pair best;
  for (int i = 0; i < 8; ++i) {
    const std::uint64_t c0 = __rdtsc();
    const std::uint64_t t = monotonic_ns();
    const std::uint64_t c1 = __rdtsc();
    if (c1 > c0 && c1 - c0 < best.width)
      best = Pair{t, c0 + (c1 - c0) / 2, c1 - c0};
  }
  return best;
}
#endif

// 50 ms against CLOCK_MONOTONIC: the pairs' width (one clock read, 46 us inside UML) is 0.1 %
// of it.
TscScale calibrate() {
  TscScale s;
#ifdef FFDRIVE_HAVE_TSC
  const Pair a = read_pair();
  timespec nap{0, 50'000'000};
  nanosleep(&nap, nullptr);
  const Pair b = read_pair();
  if (b.tsc > a.tsc && b.ns > a.ns) {
    s.ok = true;
    s.base_ns = b.ns;
    s.base_tsc = b.tsc;
    s.ns_per_tick = static_cast<double>(b.ns - a.ns) / static_cast<double>(b.tsc - a.tsc);
  }
#endif
  return s;
}

}  // namespace

std::uint64_t fast_ns() {
  static const TscScale s = calibrate();
#ifdef FFDRIVE_HAVE_TSC
  if (s.ok) {
    const std::uint64_t c = __rdtsc();
    return c <= s.base_tsc ? s.base_ns
                           : s.base_ns + static_cast<std::uint64_t>(
                                             static_cast<double>(c - s.base_tsc) * s.ns_per_tick);
  }
#endif
  return monotonic_ns();
}

bool wait_readable(hal::SocketCanPort& port, std::uint64_t timeout_ns) {
  if (port.fd() < 0)
    return false;
  pollfd p{port.fd(), POLLIN, 0};
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(timeout_ns / 1'000'000'000ull);
  ts.tv_nsec = static_cast<long>(timeout_ns % 1'000'000'000ull);
  return ppoll(&p, 1, &ts, nullptr) > 0;
}

}  // namespace ffdrive::sim
