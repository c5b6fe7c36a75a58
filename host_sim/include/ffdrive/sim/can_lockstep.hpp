#pragma once
// The firmware session's lockstep loop over SocketCAN (host only): a tick advances when the
// drive has answered its SYNC (session.inputs_ready()), so a run over vcan is deterministic
// and ticks as fast as the two programs allow. docs/hil.md.

#include <time.h>

#include <cstdint>
#include <string>

#include "ffdrive/can/protocol.hpp"
#include "ffdrive/hal/socketcan.hpp"
#include "ffdrive/sim/can_session.hpp"

namespace ffdrive::sim {

std::uint64_t monotonic_ns();
// Monotonic nanoseconds without a system call, for the per-tick timing of the loops: inside
// User-Mode Linux every clock_gettime is one (46 us measured), and a 1 ms loop cannot afford
// several a tick. The CPU's time-stamp counter, calibrated once (50 ms, on the first call)
// against CLOCK_MONOTONIC; CLOCK_MONOTONIC itself where there is no TSC.
std::uint64_t fast_ns();
// Waits until the port's socket is readable or timeout_ns passed; false on timeout or when the
// port is closed.
bool wait_readable(hal::SocketCanPort& port, std::uint64_t timeout_ns);

// Waits for the drive's heartbeat (node 1) so that no SYNC goes out before it listens. Every
// frame goes through the session's own drain (error frames read past, bus state reported).
// False after timeout_ns without one.
template <typename S>
bool wait_for_drive(hal::SocketCanPort& port, FirmwareSession<S>& session,
                    std::uint64_t timeout_ns) {
  const std::uint64_t end = monotonic_ns() + timeout_ns;
  while (!session.drive_heard() && monotonic_ns() < end) {
    wait_readable(port, 100'000'000ull);
    session.drain();
  }
  return session.drive_heard();
}

// The run's end must reach the drive, which ends on it: the NMT stop is retried, the port
// serviced (reopened, parked frames flushed) every 10 ms for up to timeout_ns while the port
// refuses it. False when it never went out.
template <typename S>
bool stop_until_sent(hal::SocketCanPort& port, FirmwareSession<S>& session,
                     std::uint64_t timeout_ns) {
  const std::uint64_t end = monotonic_ns() + timeout_ns;
  while (!session.send_stop()) {
    if (monotonic_ns() >= end)
      return false;
    timespec nap{0, 10'000'000};
    nanosleep(&nap, nullptr);
    port.service();
  }
  return port.parked() == 0u || port.service() == hal::CanStatus::kOk;
}

struct LockstepStats {
  std::uint64_t ticks = 0;
  double rtt_mean_us = 0.0, rtt_max_us = 0.0;  // SYNC out to the tick's inputs in
};

// Runs ticks until session.done(). `on_tick` is called after each one (progress). False, with
// `error` saying at which tick, when the drive gave no answer for answer_timeout_ns; the run's
// end (NMT stop) is then sent, so the drive program ends too.
template <typename S, typename OnTick>
bool run_lockstep(hal::SocketCanPort& port, FirmwareSession<S>& session,
                  std::uint64_t answer_timeout_ns, LockstepStats& stats, std::string& error,
                  OnTick&& on_tick) {
  LockstepCycles cycles;
  double rtt_sum_us = 0.0;
  fast_ns();  // calibrated here, not inside the first tick
  while (!session.done()) {
    session.begin_tick();
    const std::uint64_t sync_ns = fast_ns();
    const std::uint64_t deadline = sync_ns + answer_timeout_ns;
    // No read before the first wait: the answer cannot be there yet, and a read that finds
    // nothing is a system call wasted (46 us inside UML).
    while (!session.inputs_ready()) {
      const std::uint64_t t = fast_ns();
      if (t >= deadline) {
        session.send_stop();
        error = std::string("lockstep: no ") +
                (session.feedback_ready() ? "torque actual (0x281)" : "feedback") +
                " from the drive for " + std::to_string(answer_timeout_ns / 1'000'000'000ull) +
                " s at tick " + std::to_string(session.tick());
        return false;
      }
      wait_readable(port, deadline - t);
      session.drain();
      // An NMT stop from the bus ends the run now: the drive, stopped by the same frame, will
      // not answer this SYNC (a client ending a --commands run raced the tick here).
      if (session.done())
        return true;
      if (port.status() != hal::CanStatus::kOk)
        port.service();
    }
    const double rtt_us = static_cast<double>(fast_ns() - sync_ns) * 1e-3;
    rtt_sum_us += rtt_us;
    stats.rtt_max_us = rtt_us > stats.rtt_max_us ? rtt_us : stats.rtt_max_us;
    ++stats.ticks;
    stats.rtt_mean_us = rtt_sum_us / static_cast<double>(stats.ticks);
    cycles.cycles += 1000;
    session.finish_tick(cycles);
    on_tick(session);
  }
  return true;
}

}  // namespace ffdrive::sim
