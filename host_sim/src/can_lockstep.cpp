// Polling helpers of the lockstep loop (host only).
#include "ffdrive/sim/can_lockstep.hpp"

#include <poll.h>
#include <time.h>

namespace ffdrive::sim {

std::uint64_t monotonic_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1'000'000'000ull +
         static_cast<std::uint64_t>(ts.tv_nsec);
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
