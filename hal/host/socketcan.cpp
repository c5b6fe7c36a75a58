// SocketCAN port: raw CAN FD socket, non-blocking, error frames on (see socketcan.hpp).
#include "ffdrive/hal/socketcan.hpp"

#include <errno.h>
#include <linux/can.h>
#include <linux/can/error.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstring>

namespace ffdrive::hal {

namespace {

class SystemOps final : public SocketCanOps {
 public:
  int open_bound(const char* ifname) override {
    const int fd = ::socket(PF_CAN, SOCK_RAW | SOCK_NONBLOCK | SOCK_CLOEXEC, CAN_RAW);
    if (fd < 0)
      return -errno;
    const int on = 1;
    // CAN FD frames in both directions (needs an interface with MTU 72).
    if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FD_FRAMES, &on, sizeof on) != 0) {
      const int e = errno;
      ::close(fd);
      return -e;
    }
    // Every error class is delivered as an error frame (bus-off, controller, protocol, ...).
    const can_err_mask_t err_mask = CAN_ERR_MASK;
    if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &err_mask, sizeof err_mask) != 0) {
      const int e = errno;
      ::close(fd);
      return -e;
    }
    const unsigned index = ::if_nametoindex(ifname);
    if (index == 0) {
      const int e = errno != 0 ? errno : ENODEV;
      ::close(fd);
      return -e;
    }
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = static_cast<int>(index);
    if (::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
      const int e = errno;
      ::close(fd);
      return -e;
    }
    return fd;
  }
  long write(int fd, const void* buf, std::size_t len) override {
    const ssize_t n = ::write(fd, buf, len);
    return n < 0 ? -errno : static_cast<long>(n);
  }
  long read(int fd, void* buf, std::size_t len) override {
    const ssize_t n = ::read(fd, buf, len);
    return n < 0 ? -errno : static_cast<long>(n);
  }
  void close(int fd) override { ::close(fd); }
  unsigned if_index(const char* ifname) override { return ::if_nametoindex(ifname); }
  bool if_up(const char* ifname) override {
    const int s = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    if (s < 0)
      return false;
    ifreq req{};
    const std::size_t n = ::strnlen(ifname, IFNAMSIZ - 1);
    std::memcpy(req.ifr_name, ifname, n);  // zero-filled above: stays terminated
    const bool up = ::ioctl(s, SIOCGIFFLAGS, &req) == 0 && (req.ifr_flags & IFF_UP) != 0;
    ::close(s);
    return up;
  }
};

}  // namespace

SocketCanOps& system_socketcan_ops() {
  static SystemOps ops;
  return ops;
}

const char* to_string(CanStatus s) {
  switch (s) {
    case CanStatus::kOk:
      return "ok";
    case CanStatus::kWouldBlock:
      return "would block";
    case CanStatus::kBufferFull:
      return "buffer full (ENOBUFS)";
    case CanStatus::kNetworkDown:
      return "network down (ENETDOWN)";
    case CanStatus::kGone:
      return "interface gone";
    case CanStatus::kError:
      return "error";
  }
  return "?";
}

SocketCanPort::SocketCanPort(const char* ifname, SocketCanOps& ops) : ops_(ops) {
  const std::size_t n = ::strnlen(ifname, ifname_.size() - 1);
  std::memcpy(ifname_.data(), ifname, n);
}

SocketCanPort::~SocketCanPort() {
  if (fd_ >= 0)
    ops_.close(fd_);
}

bool SocketCanPort::open() {
  if (fd_ >= 0)
    return true;
  const int fd = ops_.open_bound(ifname_.data());
  if (fd < 0) {
    last_errno_ = -fd;
    status_ = (-fd == ENETDOWN) ? CanStatus::kNetworkDown : CanStatus::kGone;
    return false;
  }
  fd_ = fd;
  ifindex_ = ops_.if_index(ifname_.data());
  status_ = CanStatus::kOk;
  bus_state_ = CanBusState::kErrorActive;  // a new binding has seen no error yet (not counted)
  return true;
}

void SocketCanPort::mark_gone() {
  if (fd_ >= 0)
    ops_.close(fd_);
  fd_ = -1;
  ifindex_ = 0;
  status_ = CanStatus::kGone;
  ++stats_.gone;
}

CanStatus SocketCanPort::from_errno(int err) {
  last_errno_ = err;
  switch (err) {
    case EAGAIN:
      ++stats_.would_block;
      return CanStatus::kWouldBlock;
    case ENOBUFS:
      ++stats_.buffer_full;
      return CanStatus::kBufferFull;
    case ENETDOWN:
      ++stats_.network_down;
      status_ = CanStatus::kNetworkDown;
      return CanStatus::kNetworkDown;
    case ENODEV:
    case ENXIO:
    case EBADF:
      mark_gone();
      return CanStatus::kGone;
    default:
      ++stats_.other_errors;
      return CanStatus::kError;
  }
}

CanStatus SocketCanPort::write_now(const CanFrame& frame) {
  if (fd_ < 0)
    return CanStatus::kGone;
  if (frame.len > (frame.fd ? 64 : 8) || frame.id > CAN_SFF_MASK)
    return CanStatus::kError;
  canfd_frame out{};
  out.can_id = frame.id;
  out.len = frame.len;
  out.flags = frame.fd ? CANFD_BRS : 0;
  std::memcpy(out.data, frame.data.data(), frame.len);
  // A classic frame is written in its own (16-byte) layout so classic listeners see it.
  const std::size_t size = frame.fd ? CANFD_MTU : CAN_MTU;
  const long n = ops_.write(fd_, &out, size);
  if (n < 0)
    return from_errno(static_cast<int>(-n));
  if (static_cast<std::size_t>(n) != size) {
    ++stats_.other_errors;
    return CanStatus::kError;
  }
  ++stats_.sent;
  if (status_ == CanStatus::kNetworkDown)
    status_ = CanStatus::kOk;
  return CanStatus::kOk;
}

std::size_t SocketCanPort::parked() const {
  std::size_t n = 0;
  for (const Slot& s : parked_)
    n += s.used ? 1u : 0u;
  return n;
}

void SocketCanPort::park(const CanFrame& frame) {
  Slot* oldest = nullptr;
  Slot* free_slot = nullptr;
  for (Slot& s : parked_) {
    if (s.used && s.frame.id == frame.id) {
      s.frame = frame;  // the newer cyclic frame replaces the stale one, keeping its turn
      ++stats_.replaced;
      return;
    }
    if (!s.used && free_slot == nullptr)
      free_slot = &s;
    if (s.used && (oldest == nullptr || s.order < oldest->order))
      oldest = &s;
  }
  if (free_slot == nullptr) {
    free_slot = oldest;  // table full: the oldest parked frame is dropped, counted
    ++stats_.dropped;
  }
  free_slot->used = true;
  free_slot->order = park_order_++;
  free_slot->frame = frame;
  ++stats_.parked;
}

CanStatus SocketCanPort::flush_parked() {
  for (;;) {
    Slot* oldest = nullptr;
    for (Slot& s : parked_) {
      if (s.used && (oldest == nullptr || s.order < oldest->order))
        oldest = &s;
    }
    if (oldest == nullptr)
      return CanStatus::kOk;
    const CanStatus r = write_now(oldest->frame);
    if (r != CanStatus::kOk)
      return r;
    oldest->used = false;
  }
}

CanStatus SocketCanPort::send(const CanFrame& frame) {
  if (fd_ < 0)
    return CanStatus::kGone;
  if (parked() != 0) {
    const CanStatus r = flush_parked();
    if (r == CanStatus::kBufferFull || r == CanStatus::kWouldBlock) {
      park(frame);  // behind (or replacing) what is already waiting: order kept
      return r;
    }
    if (r != CanStatus::kOk)
      return r;
  }
  const CanStatus r = write_now(frame);
  if (r == CanStatus::kBufferFull || r == CanStatus::kWouldBlock)
    park(frame);
  return r;
}

CanStatus SocketCanPort::receive(CanFrame& frame) {
  if (fd_ < 0)
    return CanStatus::kGone;
  canfd_frame in{};
  const long n = ops_.read(fd_, &in, sizeof in);
  if (n < 0)
    return from_errno(static_cast<int>(-n));
  if (n != static_cast<long>(CANFD_MTU) && n != static_cast<long>(CAN_MTU)) {
    ++stats_.other_errors;
    return CanStatus::kError;
  }
  if ((in.can_id & CAN_ERR_FLAG) != 0u) {
    on_error_frame(in.can_id, in.data);
    return CanStatus::kError;
  }
  const bool fd = n == static_cast<long>(CANFD_MTU);
  frame = CanFrame{};
  // Extended or remote frames keep their flag bits, so no 11-bit protocol id can match them.
  frame.id = (in.can_id & CAN_EFF_FLAG) != 0u
                 ? (in.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_EFF_MASK))
                 : (in.can_id & (CAN_RTR_FLAG | CAN_SFF_MASK));
  frame.fd = fd;
  frame.len = in.len > (fd ? 64 : 8) ? static_cast<std::uint8_t>(fd ? 64 : 8) : in.len;
  std::memcpy(frame.data.data(), in.data, frame.len);
  ++stats_.received;
  return CanStatus::kOk;
}

void SocketCanPort::set_bus_state(CanBusState s) {
  if (s == bus_state_)
    return;
  bus_state_ = s;
  ++stats_.state_changes;
  switch (s) {
    case CanBusState::kErrorActive:
      ++stats_.to_error_active;
      break;
    case CanBusState::kErrorWarning:
      ++stats_.to_error_warning;
      break;
    case CanBusState::kErrorPassive:
      ++stats_.to_error_passive;
      break;
    case CanBusState::kBusOff:
      ++stats_.to_bus_off;
      break;
  }
}

void SocketCanPort::on_error_frame(std::uint32_t can_id, const std::uint8_t* data) {
  ++stats_.error_frames;
  const std::uint32_t cls = can_id & CAN_ERR_MASK;
  last_error_class_ = cls;
  struct ClassCounter {
    std::uint32_t bit;
    std::uint64_t SocketCanStats::*counter;
  };
  static constexpr ClassCounter kClasses[] = {
      {CAN_ERR_TX_TIMEOUT, &SocketCanStats::err_tx_timeout},
      {CAN_ERR_LOSTARB, &SocketCanStats::err_lost_arbitration},
      {CAN_ERR_CRTL, &SocketCanStats::err_controller},
      {CAN_ERR_PROT, &SocketCanStats::err_protocol},
      {CAN_ERR_TRX, &SocketCanStats::err_transceiver},
      {CAN_ERR_ACK, &SocketCanStats::err_ack},
      {CAN_ERR_BUSOFF, &SocketCanStats::bus_off},
      {CAN_ERR_BUSERROR, &SocketCanStats::err_bus_error},
      {CAN_ERR_RESTARTED, &SocketCanStats::err_restarted},
  };
  bool known = false;
  for (const ClassCounter& c : kClasses) {
    if ((cls & c.bit) != 0u) {
      ++(stats_.*c.counter);
      known = true;
    }
  }
  if (!known)
    ++stats_.err_other;

  // The state, most severe last so it wins when one frame carries several classes.
  CanBusState s = bus_state_;
  if ((cls & CAN_ERR_RESTARTED) != 0u)
    s = CanBusState::kErrorActive;
  if ((cls & CAN_ERR_CRTL) != 0u) {
    const std::uint8_t crtl = data[1];
    if ((crtl & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) != 0u)
      s = CanBusState::kErrorPassive;
    else if ((crtl & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) != 0u)
      s = CanBusState::kErrorWarning;
    else if ((crtl & CAN_ERR_CRTL_ACTIVE) != 0u)
      s = CanBusState::kErrorActive;
    // Only RX/TX overflow (or unspecified): a controller problem, no state change.
  }
  if ((cls & CAN_ERR_BUSOFF) != 0u)
    s = CanBusState::kBusOff;
  set_bus_state(s);
}

CanStatus SocketCanPort::service() {
  if (fd_ >= 0) {
    const unsigned index = ops_.if_index(ifname_.data());
    if (index == 0 || index != ifindex_) {
      mark_gone();  // deleted (or deleted and re-created: the old binding is dead)
    } else {
      const CanStatus r = flush_parked();
      if (r == CanStatus::kOk && status_ == CanStatus::kNetworkDown && ops_.if_up(ifname_.data()))
        status_ = CanStatus::kOk;
      return r == CanStatus::kOk ? status_ : r;
    }
  }
  if (ops_.if_index(ifname_.data()) != 0 && ops_.if_up(ifname_.data()) && open()) {
    ++stats_.reopens;
    return flush_parked();
  }
  return status_;
}

}  // namespace ffdrive::hal
