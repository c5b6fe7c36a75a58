// ffdrive-canfault: a fault-injecting forwarder between two SocketCAN
// interfaces, for the hil fault test (tests/hil/fault_hil.sh,
// docs/reliability.md). Frames from --a go to --b unchanged; frames from --b
// (the plant's side) go to --a through the faults: random loss, loss bursts,
// delay, duplicates, reordering (a frame swapped with the next one). It ends
// 0.2 s after forwarding an NMT stop, or at --max-s.
//
//   ffdrive-canfault --a vcan0 --b vcan1 [--loss P] [--burst-every N --burst-len L]
//                    [--delay-ms D --delay-p P] [--dup P] [--reorder P] [--seed S]
//                    [--max-s T] [--report FILE]
#include <poll.h>
#include <signal.h>
#include <time.h>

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

namespace {

using ffdrive::hal::CanFrame;
using ffdrive::hal::CanStatus;
using ffdrive::hal::SocketCanPort;

volatile sig_atomic_t g_stop = 0;

double now_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct Options {
  std::string a, b, report;
  double loss = 0.0, delay_p = 1.0, dup = 0.0, reorder = 0.0, max_s = 60.0;
  long burst_every = 0, burst_len = 0, delay_ms = 0;
  unsigned long seed = 1;
};

// A number in [lo, hi], the whole string; a whole number when `whole`.
bool number(const char* s, double lo, double hi, bool whole, double& out) {
  char* end = nullptr;
  errno = 0;
  const double x = std::strtod(s, &end);
  if (end == s || *end != '\0' || errno != 0 || !std::isfinite(x) || x < lo || x > hi ||
      (whole && x != std::floor(x)))
    return false;
  out = x;
  return true;
}

// Every bad option is named (no silent atof zero).
bool parse(int argc, char** argv, Options& o, std::string& err) {
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (i + 1 >= argc) {
      err = k + " needs a value";
      return false;
    }
    const char* v = argv[++i];
    double x = 0.0;
    auto num = [&](double lo, double hi, bool whole) {
      if (number(v, lo, hi, whole, x))
        return true;
      char buf[200];
      std::snprintf(buf, sizeof buf, "%s must be a %snumber from %g to %g, not '%s'", k.c_str(),
                    whole ? "whole " : "", lo, hi, v);
      err = buf;
      return false;
    };
    if (k == "--a") {
      o.a = v;
    } else if (k == "--b") {
      o.b = v;
    } else if (k == "--report") {
      o.report = v;
    } else if (k == "--loss" || k == "--delay-p" || k == "--dup" || k == "--reorder") {
      if (!num(0.0, 1.0, false))
        return false;
      (k == "--loss"      ? o.loss
       : k == "--delay-p" ? o.delay_p
       : k == "--dup"     ? o.dup
                          : o.reorder) = x;
    } else if (k == "--max-s") {
      if (!num(0.1, 3600.0, false))
        return false;
      o.max_s = x;
    } else if (k == "--burst-every" || k == "--burst-len" || k == "--delay-ms") {
      if (!num(0.0, 1e6, true))
        return false;
      (k == "--burst-every" ? o.burst_every
       : k == "--burst-len" ? o.burst_len
                            : o.delay_ms) = static_cast<long>(x);
    } else if (k == "--seed") {
      if (!num(0.0, 4e9, true))
        return false;
      o.seed = static_cast<unsigned long>(x);
    } else {
      err = "unknown option '" + k + "'";
      return false;
    }
  }
  if (o.a.empty() || o.b.empty()) {
    err = "--a IF and --b IF are required";
    return false;
  }
  if (o.burst_len > 0 && o.burst_every <= o.burst_len) {
    err = "--burst-every must be larger than --burst-len";
    return false;
  }
  return true;
}

struct Counts {
  unsigned long forwarded_ab = 0, forwarded_ba = 0, lost = 0, burst_lost = 0, delayed = 0,
                duplicated = 0, reordered = 0, send_failures = 0;
};

}  // namespace

int main(int argc, char** argv) {
  Options o;
  std::string err;
  if (!parse(argc, argv, o, err)) {
    std::fprintf(stderr,
                 "ffdrive-canfault: %s\n"
                 "usage: ffdrive-canfault --a IF --b IF [--loss P] [--burst-every N "
                 "--burst-len L] [--delay-ms D --delay-p P] [--dup P] [--reorder P] [--seed S] "
                 "[--max-s T] [--report FILE]\n",
                 err.c_str());
    return 2;
  }
  SocketCanPort a(o.a.c_str()), b(o.b.c_str());
  if (!a.open() || !b.open()) {
    std::fprintf(stderr, "ffdrive-canfault: cannot open %s or %s\n", o.a.c_str(), o.b.c_str());
    return 1;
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
