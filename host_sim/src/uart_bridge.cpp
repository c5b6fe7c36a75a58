// The host side of the board's CAN port over its UART (see uart_bridge.hpp).
#include "ffdrive/sim/uart_bridge.hpp"

#include <errno.h>
#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <termios.h>
#include <unistd.h>

#include <cstring>

namespace ffdrive::sim {

namespace {

bool starts_with(const std::string& s, const char* prefix) {
  return s.rfind(prefix, 0) == 0;
}

int set_nonblocking(int fd, std::string& error) {
  const int flags = ::fcntl(fd, F_GETFL);
  if (flags < 0 || ::fcntl(fd, F_SETFL, flags | O_NONBLOCK) != 0) {
    error = std::string("cannot make the descriptor non-blocking: ") + std::strerror(errno);
    ::close(fd);
    return -1;
  }
  return fd;
}

std::string describe(const SerialEndpoint& ep) {
  switch (ep.kind) {
    case SerialEndpoint::Kind::kUnix:
      return "unix:" + ep.path;
    case SerialEndpoint::Kind::kTcp:
      return "tcp:" + ep.host + ":" + std::to_string(ep.port);
    case SerialEndpoint::Kind::kPath:
      return ep.path;
  }
  return "?";
}

}  // namespace

bool parse_serial_endpoint(const std::string& spec, SerialEndpoint& out, std::string& error) {
  out = SerialEndpoint{};
  if (starts_with(spec, "unix:")) {
    out.kind = SerialEndpoint::Kind::kUnix;
    out.path = spec.substr(5);
    if (out.path.empty()) {
      error = "unix: needs a socket path (unix:PATH)";
      return false;
    }
    if (out.path.size() >= sizeof(sockaddr_un{}.sun_path)) {
      error = "the socket path is longer than a Unix socket address holds (107 bytes)";
      return false;
    }
    return true;
  }
  if (starts_with(spec, "tcp:")) {
    out.kind = SerialEndpoint::Kind::kTcp;
    const std::string rest = spec.substr(4);
    const std::size_t colon = rest.rfind(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == rest.size()) {
      error = "tcp: needs a host and a port (tcp:HOST:PORT)";
      return false;
    }
    out.host = rest.substr(0, colon);
    const std::string port = rest.substr(colon + 1);
    unsigned long value = 0;
    for (char c : port) {
      if (c < '0' || c > '9' || value > 65535) {
        error = "tcp: the port must be a number 1..65535, not '" + port + "'";
        return false;
      }
      value = value * 10 + static_cast<unsigned long>(c - '0');
    }
    if (value == 0 || value > 65535) {
      error = "tcp: the port must be a number 1..65535, not '" + port + "'";
      return false;
    }
    out.port = static_cast<std::uint16_t>(value);
    return true;
  }
  if (spec.empty()) {
    error = "an empty serial endpoint";
    return false;
  }
  out.kind = SerialEndpoint::Kind::kPath;
  out.path = spec;
  return true;
}

int open_serial_endpoint(const SerialEndpoint& ep, std::string& error) {
  switch (ep.kind) {
    case SerialEndpoint::Kind::kUnix: {
      const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
      if (fd < 0) {
        error = std::string("socket: ") + std::strerror(errno);
        return -1;
      }
      sockaddr_un addr{};
      addr.sun_family = AF_UNIX;
      std::memcpy(addr.sun_path, ep.path.c_str(), ep.path.size() + 1);  // length checked
      if (::connect(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
        error = "cannot connect to " + describe(ep) + ": " + std::strerror(errno) +
                " (is QEMU running with -serial unix:" + ep.path + ",server=on?)";
        ::close(fd);
        return -1;
      }
      return set_nonblocking(fd, error);
    }
    case SerialEndpoint::Kind::kTcp: {
      addrinfo hints{};
      hints.ai_family = AF_UNSPEC;
      hints.ai_socktype = SOCK_STREAM;
      addrinfo* res = nullptr;
      const std::string port = std::to_string(ep.port);
      const int rc = ::getaddrinfo(ep.host.c_str(), port.c_str(), &hints, &res);
      if (rc != 0) {
        error = "cannot resolve " + ep.host + ": " + ::gai_strerror(rc);
        return -1;
      }
      int fd = -1;
      int last = 0;
      for (addrinfo* a = res; a != nullptr && fd < 0; a = a->ai_next) {
        fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC, a->ai_protocol);
        if (fd < 0) {
          last = errno;
          continue;
        }
        if (::connect(fd, a->ai_addr, a->ai_addrlen) != 0) {
          last = errno;
          ::close(fd);
          fd = -1;
        }
      }
      ::freeaddrinfo(res);
      if (fd < 0) {
        error = "cannot connect to " + describe(ep) + ": " + std::strerror(last) +
                " (is QEMU running with -serial tcp:" + ep.host + ":" + port + ",server=on?)";
        return -1;
      }
      return set_nonblocking(fd, error);
    }
    case SerialEndpoint::Kind::kPath: {
      const int fd = ::open(ep.path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
      if (fd < 0) {
        error = "cannot open " + ep.path + ": " + std::strerror(errno);
        return -1;
      }
      // A terminal (the pty QEMU made) would translate and echo bytes: raw mode, 8 bits.
      termios tio{};
      if (::isatty(fd) != 0 && ::tcgetattr(fd, &tio) == 0) {
        ::cfmakeraw(&tio);
        if (::tcsetattr(fd, TCSANOW, &tio) != 0) {
          error = "cannot put " + ep.path + " in raw mode: " + std::strerror(errno);
          ::close(fd);
          return -1;
        }
      }
      return fd;
    }
  }
  error = "unknown endpoint kind";
  return -1;
}

UartBridge::UartBridge(int stream_fd, hal::CanPort& can, int can_fd)
    : stream_fd_(stream_fd), can_(can), can_fd_(can_fd) {
  out_.reserve(kStreamQueueBytes);
}

void UartBridge::fail(int err) {
  end_ = End::kFailed;
  errno_ = err;
}

bool UartBridge::step(int timeout_ms) {
  if (end_ != End::kRunning)
    return false;
  pollfd fds[2] = {};
  nfds_t n = 0;
  fds[n++] = {stream_fd_, static_cast<short>(POLLIN | (stream_queued() > 0 ? POLLOUT : 0)), 0};
  if (can_fd_ >= 0)
    fds[n++] = {can_fd_, POLLIN, 0};
  // Without a descriptor for the CAN port it is read every step: wait less.
  const int wait_ms = can_fd_ >= 0 ? timeout_ms : (timeout_ms < 1 ? timeout_ms : 1);
  const int rc = ::poll(fds, n, wait_ms);
  if (rc < 0 && errno != EINTR) {
    fail(errno);
    return false;
  }
  read_stream();
  if (end_ == End::kRunning)
    read_can();
  if (end_ == End::kRunning)
    write_stream();
  return end_ == End::kRunning;
}

void UartBridge::read_stream() {
  std::uint8_t buf[4096];
  // Whatever is there now, in chunks (a bounded number: the CAN side gets its turn).
  for (int chunk = 0; chunk < 16; ++chunk) {
    const ssize_t got = ::read(stream_fd_, buf, sizeof buf);
    if (got == 0) {
      end_ = End::kClosed;
      return;
    }
    if (got < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)
        return;
      fail(errno);  // EIO: the pty's other side closed; ECONNRESET: QEMU went away
      return;
    }
    stats_.stream_bytes_in += static_cast<std::uint64_t>(got);
    hal::CanFrame f;
    for (ssize_t i = 0; i < got; ++i) {
      if (!decoder_.feed(buf[i], f))
        continue;
      switch (can_.send(f)) {
        case hal::CanStatus::kOk:
          ++stats_.frames_to_can;
          break;
        case hal::CanStatus::kBufferFull:
        case hal::CanStatus::kWouldBlock:
          ++stats_.to_can_full;
          break;
        case hal::CanStatus::kNetworkDown:
          ++stats_.to_can_down;
          break;
        case hal::CanStatus::kGone:
          ++stats_.to_can_gone;
          break;
        case hal::CanStatus::kError:
          ++stats_.to_can_error;
          break;
      }
    }
    if (static_cast<std::size_t>(got) < sizeof buf)
      return;
  }
}

void UartBridge::read_can() {
  hal::CanFrame f;
  for (std::size_t k = 0; k < kMaxCanFramesPerStep; ++k) {
    const hal::CanStatus st = can_.receive(f);
    if (st == hal::CanStatus::kError) {
      ++stats_.can_rx_errors;
      continue;
    }
    if (st != hal::CanStatus::kOk)
      return;  // nothing pending, or the port is down/gone (the caller services it)
    std::uint8_t bytes[node::kSerialMaxEncodedBytes];
    const std::size_t n = node::encode_serial_frame(f, bytes, sizeof bytes);
    if (n == 0) {
      ++stats_.to_stream_illegal;
      continue;
    }
    if (stream_queued() + n > kStreamQueueBytes) {
      ++stats_.to_stream_dropped;
      continue;
    }
    if (out_head_ > 0 && out_.size() + n > kStreamQueueBytes) {  // compact before growing
      out_.erase(out_.begin(), out_.begin() + static_cast<std::ptrdiff_t>(out_head_));
      out_head_ = 0;
    }
    out_.insert(out_.end(), bytes, bytes + n);
    ++stats_.frames_to_stream;
  }
}

void UartBridge::write_stream() {
  while (stream_queued() > 0) {
    const ssize_t put = ::send(stream_fd_, out_.data() + out_head_, stream_queued(), MSG_NOSIGNAL);
    ssize_t done = put;
    if (put < 0 && errno == ENOTSOCK)  // a pty or another character device
      done = ::write(stream_fd_, out_.data() + out_head_, stream_queued());
    if (done < 0) {
      if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR)
        return;
      fail(errno);  // EPIPE, ECONNRESET: QEMU went away
      return;
    }
    out_head_ += static_cast<std::size_t>(done);
    stats_.stream_bytes_out += static_cast<std::uint64_t>(done);
  }
  out_.clear();
  out_head_ = 0;
}

std::string UartBridge::counters() const {
  const node::SerialDecodeStats& d = decoder_.stats();
  std::string s;
  auto line = [&s](const char* key, std::uint64_t v) {
    s += key;
    s += '=';
    s += std::to_string(v);
    s += '\n';
  };
  line("stream_bytes_in", stats_.stream_bytes_in);
  line("stream_bytes_out", stats_.stream_bytes_out);
  line("frames_stream_to_can", stats_.frames_to_can);
  line("to_can_full", stats_.to_can_full);
  line("to_can_down", stats_.to_can_down);
  line("to_can_gone", stats_.to_can_gone);
  line("to_can_error", stats_.to_can_error);
  line("frames_can_to_stream", stats_.frames_to_stream);
  line("to_stream_dropped", stats_.to_stream_dropped);
  line("to_stream_illegal", stats_.to_stream_illegal);
  line("can_rx_errors", stats_.can_rx_errors);
  line("decoded_frames", d.frames);
  line("drop_truncated", d.truncated);
  line("drop_bad_length", d.bad_length);
  line("drop_bad_fd_length", d.bad_fd_length);
  line("drop_bad_header", d.bad_header);
  line("drop_overlong", d.overlong);
  line("drop_bad_check", d.bad_check);
  line("garbage_bytes", d.garbage_bytes);
  return s;
}

}  // namespace ffdrive::sim
