#pragma once
// The host side of the board's CAN port over its UART (docs/hil.md, "The board's CAN port over
// its UART"): QEMU connects the MPS2 board's UART0 to a character device (a Unix or TCP socket,
// a pty); the bridge decodes the framed byte stream (node/serial_frame.hpp) into CAN frames for
// a CAN port (SocketCAN in ffdrive-uart-bridge) and encodes every frame the port receives into
// the stream. The port's own frames do not come back to it: SocketCAN delivers a socket's frames
// to the other sockets on the interface, not to itself (CAN_RAW_RECV_OWN_MSGS stays off), and
// the memory bus does the same.
//
// Host only (POSIX file descriptors, poll).

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "ffdrive/hal/hal.hpp"
#include "ffdrive/node/serial_frame.hpp"

namespace ffdrive::sim {

// Where QEMU's serial character device is:
//   unix:PATH        a Unix stream socket (QEMU: -serial unix:PATH,server=on)
//   tcp:HOST:PORT    a TCP socket (QEMU: -serial tcp:HOST:PORT,server=on)
//   PATH             anything else: a pty (QEMU: -serial pty prints /dev/pts/N) or another
//                    character device, opened read-write (a terminal is put in raw mode)
struct SerialEndpoint {
  enum class Kind : std::uint8_t { kUnix, kTcp, kPath };
  Kind kind = Kind::kPath;
  std::string path;  // kUnix, kPath
  std::string host;  // kTcp
  std::uint16_t port = 0;
};

// false (and `error` says why) when `spec` is not of one of the forms above.
bool parse_serial_endpoint(const std::string& spec, SerialEndpoint& out, std::string& error);
// A connected, non-blocking descriptor, or -1 (and `error` says why).
int open_serial_endpoint(const SerialEndpoint& ep, std::string& error);

struct UartBridgeStats {
  std::uint64_t stream_bytes_in = 0, stream_bytes_out = 0;
  std::uint64_t frames_to_can = 0;  // decoded from the stream and accepted by the CAN port
  // Decoded frames the CAN port did not take at once, by its answer: full (SocketCAN parks the
  // frame and sends it on its next service), network down, interface gone, other error.
  std::uint64_t to_can_full = 0, to_can_down = 0, to_can_gone = 0, to_can_error = 0;
  std::uint64_t frames_to_stream = 0;   // received from the CAN port and queued to the stream
  std::uint64_t to_stream_dropped = 0;  // not queued: the stream's queue was full (board stalled)
  std::uint64_t to_stream_illegal = 0;  // not queued: a frame the framing cannot carry
  std::uint64_t can_rx_errors = 0;      // the CAN port's receive answered kError (error frames)
};

class UartBridge {
 public:
  // Bytes queued for the stream at most (900 largest frames): beyond it the board is not
  // reading and CAN frames for it are dropped and counted.
  static constexpr std::size_t kStreamQueueBytes = 64 * 1024;
  // CAN frames moved to the stream per step at most (the step stays bounded on a busy bus).
  static constexpr std::size_t kMaxCanFramesPerStep = 1000;

  enum class End : std::uint8_t { kRunning, kClosed, kFailed };

  // `stream_fd`: a non-blocking descriptor (not owned). `can_fd` >= 0: the CAN port's descriptor
  // for poll (set_can_fd when it changes); -1: the port is polled by calling receive.
  UartBridge(int stream_fd, hal::CanPort& can, int can_fd = -1);

  void set_can_fd(int fd) { can_fd_ = fd; }
  // Waits up to `timeout_ms` for the stream or the CAN port, then moves what is ready both ways.
  // false once the stream has ended: end() says how, error() gives the errno of a failure.
  bool step(int timeout_ms);

  End end() const { return end_; }
  int error() const { return errno_; }
  const UartBridgeStats& stats() const { return stats_; }
  const node::SerialDecodeStats& decode_stats() const { return decoder_.stats(); }
  std::size_t stream_queued() const { return out_.size() - out_head_; }
  // The counters as key=value lines.
  std::string counters() const;

 private:
  void read_stream();
  void read_can();
  void write_stream();
  void fail(int err);

  int stream_fd_;
  hal::CanPort& can_;
  int can_fd_;
  node::SerialFrameDecoder decoder_;
  std::vector<std::uint8_t> out_;  // bytes for the stream, out_[out_head_..] not yet written
  std::size_t out_head_ = 0;
  End end_ = End::kRunning;
  int errno_ = 0;
  UartBridgeStats stats_;
};

}  // namespace ffdrive::sim
