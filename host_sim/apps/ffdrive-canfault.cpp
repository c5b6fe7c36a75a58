// ffdrive-canfault: a fault-injecting forwarder between two SocketCAN
// interfaces, for the hil fault test (tests/hil/fault_hil.sh,
// docs/reliability.md). Frames from --a go to --b unchanged; frames from --b
// (the plant's side) go to --a through the faults: random loss, loss bursts,
// delay, duplicates. It ends 0.2 s after forwarding an NMT stop, or at --max-s.
//
//   ffdrive-canfault --a vcan0 --b vcan1 [--loss P] [--burst-every N
//   --burst-len L]
//                    [--delay-ms D --delay-p P] [--dup P] [--seed S] [--max-s
//                    T]
//                    [--report FILE]
#include <poll.h>
#include <time.h>

#include <cstdio>
#include <cstdlib>
#include <deque>
#include <random>
#include <string>

#include "ffdrive/can/protocol.hpp"
#include "ffdrive/hal/socketcan.hpp"

namespace {

using ffdrive::hal::CanFrame;
using ffdrive::hal::CanStatus;
using ffdrive::hal::SocketCanPort;

double now_s() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

struct Options {
  std::string a, b, report;
  double loss = 0.0, delay_p = 1.0, dup = 0.0, max_s = 60.0;
  long burst_every = 0, burst_len = 0, delay_ms = 0;
  unsigned long seed = 1;
};

bool parse(int argc, char** argv, Options& o) {
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (i + 1 >= argc)
      return false;
    const char* v = argv[++i];
    if (k == "--a")
      o.a = v;
    else if (k == "--b")
      o.b = v;
    else if (k == "--report")
      o.report = v;
    else if (k == "--loss")
      o.loss = std::atof(v);
    else if (k == "--delay-p")
      o.delay_p = std::atof(v);
    else if (k == "--dup")
      o.dup = std::atof(v);
    else if (k == "--max-s")
      o.max_s = std::atof(v);
    else if (k == "--burst-every")
      o.burst_every = std::atol(v);
    else if (k == "--burst-len")
      o.burst_len = std::atol(v);
    else if (k == "--delay-ms")
      o.delay_ms = std::atol(v);
    else if (k == "--seed")
      o.seed = std::strtoul(v, nullptr, 10);
    else
      return false;
  }
  return !o.a.empty() && !o.b.empty() && o.loss >= 0.0 && o.loss <= 1.0 && o.dup >= 0.0 &&
         o.dup <= 1.0 && o.delay_ms >= 0 && o.burst_every >= 0 && o.burst_len >= 0;
}

struct Counts {
  unsigned long forwarded_ab = 0, forwarded_ba = 0, lost = 0, burst_lost = 0, delayed = 0,
                duplicated = 0, send_failures = 0;
};

}  // namespace

int main(int argc, char** argv) {
  Options o;
  if (!parse(argc, argv, o)) {
    std::fprintf(stderr,
                 "usage: ffdrive-canfault --a IF --b IF [--loss P] [--burst-every N "
                 "--burst-len L] [--delay-ms D --delay-p P] [--dup P] [--seed S] "
                 "[--max-s T] "
                 "[--report FILE]\n");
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
  Counts c;
  const double t0 = now_s();
  double stop_at = -1.0;
  unsigned long from_b = 0;  // frames seen from the plant side (burst clock)
  auto send = [&](SocketCanPort& p, const CanFrame& f) {
    if (p.send(f) != CanStatus::kOk)
      ++c.send_failures;
  };
  for (;;) {
    const double t = now_s();
    if (t - t0 > o.max_s || (stop_at > 0.0 && t > stop_at))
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
      send(a, f);
      ++c.forwarded_ba;
      if (u(rng) < o.dup) {
        send(a, f);
        ++c.duplicated;
      }
    }
  }
  if (!o.report.empty()) {
    if (std::FILE* r = std::fopen(o.report.c_str(), "w")) {
      std::fprintf(r,
                   "forwarded_fw_to_plant=%lu\nforwarded_plant_to_fw=%lu\nlost=%lu\n"
                   "burst_lost=%lu\ndelayed=%lu\nduplicated=%lu\nsend_failures=%lu\n",
                   c.forwarded_ab, c.forwarded_ba, c.lost, c.burst_lost, c.delayed, c.duplicated,
                   c.send_failures);
      std::fclose(r);
    }
  }
  return 0;
}
