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

// How long a loop has waited for its peer, summed over its waits: each observation adds the
// clock's advance since the last one, but at most max_step_ns. A machine that stops and
// resumes (a CI virtual machine paused, both programs SIGSTOPped) comes back with every clock
// seconds on; judged by the clock alone each side would time the other out on its first
// read, though neither missed a frame. The loops wait in slices shorter than max_step_ns, so
// a peer that is really silent still times out after timeout_ns of waiting.
class PeerTimeout {
 public:
  PeerTimeout(std::uint64_t timeout_ns, std::uint64_t max_step_ns)
      : timeout_ns_(timeout_ns), max_step_ns_(max_step_ns) {}
  // Heard from the peer (or started waiting) at now_ns.
  void restart(std::uint64_t now_ns) {
    last_ns_ = now_ns;
    waited_ns_ = 0;
  }
  // Counts the wait up to now_ns; true once timeout_ns of it has passed.
  bool expired(std::uint64_t now_ns) {
    const std::uint64_t step = now_ns > last_ns_ ? now_ns - last_ns_ : 0u;
    last_ns_ = now_ns;
    waited_ns_ += step < max_step_ns_ ? step : max_step_ns_;
    return waited_ns_ >= timeout_ns_;
  }
  std::uint64_t waited_ns() const { return waited_ns_; }
  std::uint64_t remaining_ns() const {
    return waited_ns_ < timeout_ns_ ? timeout_ns_ - waited_ns_ : 0u;
  }

 private:
  std::uint64_t timeout_ns_, max_step_ns_;
  std::uint64_t last_ns_ = 0, waited_ns_ = 0;
};

// The lockstep loop's wait slice and the most one observation of its answer timeout counts.
inline constexpr std::uint64_t kWaitSliceNs = 100'000'000ull;
inline constexpr std::uint64_t kMaxWaitStepNs = 250'000'000ull;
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
// `error` saying at which tick, when the drive gave no answer in answer_timeout_ns of waiting
// (PeerTimeout: a pause of the whole machine does not count); the run's end (NMT stop) is then
// sent, so the drive program ends too.
template <typename S, typename OnTick>
bool run_lockstep(hal::SocketCanPort& port, FirmwareSession<S>& session,
                  std::uint64_t answer_timeout_ns, LockstepStats& stats, std::string& error,
                  OnTick&& on_tick) {
  LockstepCycles cycles;
  double rtt_sum_us = 0.0;
  fast_ns();  // calibrated here, not inside the first tick
  PeerTimeout answer(answer_timeout_ns, kMaxWaitStepNs);
  while (!session.done()) {
    session.begin_tick();
    const std::uint64_t sync_ns = fast_ns();
    answer.restart(sync_ns);
    // No read before the first wait: the answer cannot be there yet, and a read that finds
    // nothing is a system call wasted (46 us inside UML).
    while (!session.inputs_ready()) {
      if (answer.expired(fast_ns())) {
        session.send_stop();
        error = std::string("lockstep: no ") +
                (session.feedback_ready() ? "torque actual (0x281)" : "feedback") +
                " from the drive in " + std::to_string(answer_timeout_ns / 1'000'000'000ull) +
                " s of waiting at tick " + std::to_string(session.tick());
        return false;
      }
      const std::uint64_t left = answer.remaining_ns();
      wait_readable(port, left < kWaitSliceNs ? left : kWaitSliceNs);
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
