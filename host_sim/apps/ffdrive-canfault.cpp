// ffdrive-canfault: a fault-injecting forwarder between two SocketCAN
// interfaces, for the hil fault test (tests/hil/fault_hil.sh,
// docs/reliability.md). Frames from --a go to --b unchanged; frames from --b
// (the plant's side) go to --a through the faults: random loss, loss bursts,
// delay, duplicates, reordering (a frame swapped with the next one). It ends
// 0.2 s after forwarding an NMT stop, or at --max-s (--help lists the options).
//
//   ffdrive-canfault --a vcan0 --b vcan1 [--loss P] [--burst-every N --burst-len L]
//                    [--delay-ms D --delay-p P] [--dup P] [--reorder P] [--seed S]
//                    [--max-s T] [--report FILE]
#include <poll.h>
#include <signal.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <deque>
#include <optional>
#include <random>
#include <string>

#include "ffdrive/can/protocol.hpp"
#include "ffdrive/hal/socketcan.hpp"
#include "ffdrive/sim/can_lockstep.hpp"
#include "ffdrive/sim/cli.hpp"

namespace {

using ffdrive::hal::CanFrame;
using ffdrive::hal::CanStatus;
using ffdrive::hal::SocketCanPort;
namespace cli = ffdrive::sim::cli;

volatile sig_atomic_t g_stop = 0;

double now_s() {
  return 1e-9 * static_cast<double>(ffdrive::sim::monotonic_ns());
}

struct Options {
  std::string a, b, report;
  double loss = 0.0, delay_p = 1.0, dup = 0.0, reorder = 0.0, max_s = 60.0;
  long burst_every = 0, burst_len = 0, delay_ms = 0;
  unsigned long seed = 1;
};

void add_options(CLI::App& app, Options& o) {
  app.add_option("--a", o.a, "the firmware's interface: its frames go to --b unchanged")
      ->type_name("IF")
      ->required();
  app.add_option("--b", o.b, "the plant's interface: its frames go to --a through the faults")
      ->type_name("IF")
      ->required();
  cli::add_real(app, "--loss", o.loss, 0.0, 1.0, "probability that a frame is lost", "P");
  cli::add_whole(app, "--burst-every", o.burst_every, 0, 1'000'000,
                 "a loss burst at every N-th frame (0: none)");
  cli::add_whole(app, "--burst-len", o.burst_len, 0, 1'000'000,
                 "frames lost in a row per burst (less than --burst-every)", "L");
  cli::add_whole(app, "--delay-ms", o.delay_ms, 0, 1'000'000, "delay of a delayed frame, ms", "D");
  cli::add_real(app, "--delay-p", o.delay_p, 0.0, 1.0,
                "probability that a frame is delayed (with --delay-ms)", "P");
  cli::add_real(app, "--dup", o.dup, 0.0, 1.0, "probability that a frame is sent twice", "P");
  cli::add_real(app, "--reorder", o.reorder, 0.0, 1.0,
                "probability that a frame is swapped with the next one", "P");
  cli::add_whole(app, "--seed", o.seed, 0, 4'000'000'000ull, "the faults' random sequence", "S");
  cli::add_real(app, "--max-s", o.max_s, 0.1, 3600.0,
                "end after T s (else 0.2 s after forwarding an NMT stop)", "T");
  app.add_option("--report", o.report, "write the counters here (key=value lines) at the end")
      ->type_name("FILE")
      ->default_str("none");
}

struct Counts {
  unsigned long forwarded_ab = 0, forwarded_ba = 0, lost = 0, burst_lost = 0, delayed = 0,
                duplicated = 0, reordered = 0, send_failures = 0;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "A fault-injecting forwarder between two SocketCAN interfaces, for the hil fault tests "
      "(docs/reliability.md): frames from --a go to --b unchanged, frames from --b go to --a "
      "through the faults (loss, loss bursts, delay, duplicates, reordering). Ends 0.2 s after "
      "forwarding an NMT stop, at --max-s, or on SIGTERM/SIGINT, and writes --report.",
      "ffdrive-canfault"};
  Options o;
  add_options(app, o);
  cli::configure(app, "1 an interface cannot be opened");
  if (const int rc = cli::parse(app, argc, argv); rc >= 0)
    return rc;
  if (o.burst_len > 0 && o.burst_every <= o.burst_len)
    return cli::usage_error(app, "--burst-every must be larger than --burst-len");
  SocketCanPort a(o.a.c_str()), b(o.b.c_str());
  if (!a.open() || !b.open()) {
    cli::fail("ffdrive-canfault", "cannot open " + o.a + " or " + o.b);
    return cli::kExitGoalMissed;
  }
  std::mt19937_64 rng(o.seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  struct Held {
    double due_s;
    CanFrame frame;
  };
  std::deque<Held> delayed;
  std::optional<CanFrame> swapped;  // reordering: held until the next frame has gone out
  Counts c;
  const double t0 = now_s();
  double stop_at = -1.0;
  unsigned long from_b = 0;  // frames seen from the plant side (burst clock)
  auto send = [&](SocketCanPort& p, const CanFrame& f) {
    if (p.send(f) != CanStatus::kOk)
      ++c.send_failures;
  };
  // SIGTERM/SIGINT end the run like --max-s: the report is still written.
  struct sigaction sa {};
  sa.sa_handler = [](int) { g_stop = 1; };
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  for (;;) {
    const double t = now_s();
    if (g_stop != 0 || t - t0 > o.max_s || (stop_at > 0.0 && t > stop_at))
      break;
    while (!delayed.empty() && delayed.front().due_s <= t) {
      send(a, delayed.front().frame);
      delayed.pop_front();
    }
    pollfd fds[2] = {{a.fd(), POLLIN, 0}, {b.fd(), POLLIN, 0}};
    ::poll(fds, 2, 1);
    CanFrame f;
    while (a.receive(f) == CanStatus::kOk) {
      send(b, f);
      ++c.forwarded_ab;
      if (f.id == ffdrive::can::kNmtId && f.len >= 1 && f.data[0] == ffdrive::can::kNmtStop)
        stop_at = now_s() + 0.2;
    }
    while (b.receive(f) == CanStatus::kOk) {
      ++from_b;
      if (o.burst_every > 0 &&
          static_cast<long>(from_b % static_cast<unsigned long>(o.burst_every)) < o.burst_len) {
        ++c.burst_lost;
        continue;
      }
      if (u(rng) < o.loss) {
        ++c.lost;
        continue;
      }
      if (o.delay_ms > 0 && u(rng) < o.delay_p) {
        delayed.push_back({now_s() + 1e-3 * static_cast<double>(o.delay_ms), f});
        ++c.delayed;
        continue;
      }
      if (!swapped && o.reorder > 0.0 && u(rng) < o.reorder) {
        swapped = f;  // goes out right after the next frame
        ++c.reordered;
        continue;
      }
      send(a, f);
      ++c.forwarded_ba;
      if (u(rng) < o.dup) {
        send(a, f);
        ++c.duplicated;
      }
      if (swapped) {
        send(a, *swapped);
        ++c.forwarded_ba;
        swapped.reset();
      }
    }
  }
  if (!o.report.empty()) {
    if (std::FILE* r = std::fopen(o.report.c_str(), "w")) {
      std::fprintf(r,
                   "forwarded_fw_to_plant=%lu\nforwarded_plant_to_fw=%lu\nlost=%lu\n"
                   "burst_lost=%lu\ndelayed=%lu\nduplicated=%lu\nreordered=%lu\n"
                   "send_failures=%lu\n",
                   c.forwarded_ab, c.forwarded_ba, c.lost, c.burst_lost, c.delayed, c.duplicated,
                   c.reordered, c.send_failures);
      std::fclose(r);
    }
  }
  return 0;
}
