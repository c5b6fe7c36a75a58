// ffdrive-uart-bridge: the host side of the MCU board's CAN port over its UART (docs/hil.md,
// "The board's CAN port over its UART"). QEMU's MPS2 boards have no CAN controller; the board
// frames its CAN frames on UART0 (docs/protocol.md, "CAN frames over the UART") and QEMU
// connects UART0 to a character device. The bridge decodes the stream into frames on a
// SocketCAN interface and encodes every frame it receives there into the stream (its own frames
// do not come back: SocketCAN does not loop a socket's frames to itself). It runs until SIGINT
// or SIGTERM, --max-s, or the stream ends, and prints its counters (key=value) on stdout.
//
//   ffdrive-uart-bridge --serial unix:PATH|tcp:HOST:PORT|PATH --can IF [--max-s T]
//                       [--report FILE]
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

#include "ffdrive/hal/socketcan.hpp"
#include "ffdrive/sim/can_lockstep.hpp"
#include "ffdrive/sim/cli.hpp"
#include "ffdrive/sim/uart_bridge.hpp"

namespace {

namespace cli = ffdrive::sim::cli;
using ffdrive::sim::SerialEndpoint;
using ffdrive::sim::UartBridge;

constexpr const char* kProgram = "ffdrive-uart-bridge";
volatile sig_atomic_t g_stop = 0;

double now_s() {
  return 1e-9 * static_cast<double>(ffdrive::sim::monotonic_ns());
}

struct Options {
  std::string serial, can, report;
  double max_s = 0.0;
};

std::string socket_counters(const ffdrive::hal::SocketCanStats& s) {
  std::string out;
  auto line = [&out](const char* key, std::uint64_t v) {
    out += key;
    out += '=';
    out += std::to_string(v);
    out += '\n';
  };
  line("can_sent", s.sent);
  line("can_received", s.received);
  line("can_parked", s.parked);
  line("can_parked_replaced", s.replaced);
  line("can_parked_dropped", s.dropped);
  line("can_error_frames", s.error_frames);
  line("can_reopens", s.reopens);
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "The host side of the MCU board's CAN port over its UART (docs/hil.md): decodes the framed "
      "byte stream of QEMU's serial character device into CAN frames on a SocketCAN interface, "
      "and encodes every frame received there into the stream. Runs until SIGINT/SIGTERM, "
      "--max-s or the end of the stream, then prints its counters (key=value lines).",
      kProgram};
  Options o;
  app.add_option("--serial", o.serial,
                 "QEMU's serial chardev: unix:PATH (-serial unix:PATH,server=on), "
                 "tcp:HOST:PORT (-serial tcp:HOST:PORT,server=on) or a pty path (-serial pty)")
      ->type_name("ENDPOINT")
      ->required();
  app.add_option("--can", o.can, "the SocketCAN interface (vcan0, can0, ...)")
      ->type_name("IF")
      ->required();
  cli::add_real(app, "--max-s", o.max_s, 0.0, 1e6, "end after T s (0: run until a signal)", "T");
  app.add_option("--report", o.report, "also write the counters here at the end")
      ->type_name("FILE")
      ->default_str("none");
  // A serial endpoint or an interface that cannot be opened is an input error (2).
  cli::configure(app, "1 the serial stream ended or failed during the run (QEMU closed it)");
  if (const int rc = cli::parse(app, argc, argv); rc >= 0)
    return rc;
  SerialEndpoint ep;
  std::string error;
  if (!ffdrive::sim::parse_serial_endpoint(o.serial, ep, error))
    return cli::usage_error(app, "--serial: " + error);

  ffdrive::hal::SocketCanPort can(o.can.c_str());
  if (!can.open())
    return cli::fail(kProgram, "cannot open the CAN interface " + o.can + ": " +
                                   std::strerror(can.last_errno()));
  // The report file is opened before the run, so a bad path is refused before anything is
  // bridged rather than losing the counters at the end.
  std::FILE* report = nullptr;
  if (!o.report.empty()) {
    report = std::fopen(o.report.c_str(), "w");
    if (report == nullptr)
      return cli::fail(kProgram, "cannot write " + o.report + ": " + std::strerror(errno));
  }
  const int fd = ffdrive::sim::open_serial_endpoint(ep, error);
  if (fd < 0)
    return cli::fail(kProgram, error);

  // A closed socket answers the next send with EPIPE (handled), not a signal.
  signal(SIGPIPE, SIG_IGN);
  struct sigaction sa {};
  sa.sa_handler = [](int) { g_stop = 1; };
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);

  UartBridge bridge(fd, can, can.fd());
  const double t0 = now_s();
  while (g_stop == 0 && (o.max_s <= 0.0 || now_s() - t0 < o.max_s)) {
    can.service();  // parked frames out, a vanished interface reopened
    bridge.set_can_fd(can.fd());
    if (!bridge.step(10))
      break;
  }
  const std::string counters = bridge.counters() + socket_counters(can.stats());
  std::fputs(counters.c_str(), stdout);
  std::fflush(stdout);
  ::close(fd);
  if (report != nullptr) {
    const bool written = std::fputs(counters.c_str(), report) >= 0;
    if (std::fclose(report) != 0 || !written)
      return cli::fail(kProgram, "cannot write the counters to " + o.report);
  }
  switch (bridge.end()) {
    case UartBridge::End::kRunning:
      return cli::kExitOk;  // a signal or --max-s
    case UartBridge::End::kClosed:
      std::fprintf(stderr, "%s: the serial stream %s was closed (QEMU ended?)\n", kProgram,
                   o.serial.c_str());
      return cli::kExitGoalMissed;
    case UartBridge::End::kFailed:
      std::fprintf(stderr, "%s: the serial stream %s failed: %s\n", kProgram, o.serial.c_str(),
                   std::strerror(bridge.error()));
      return cli::kExitGoalMissed;
  }
  return cli::kExitGoalMissed;
}
