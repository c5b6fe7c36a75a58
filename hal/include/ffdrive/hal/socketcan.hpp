#pragma once
// SocketCAN port (host): a raw CAN socket with CAN FD frames enabled, non-blocking, error
// frames enabled, on one interface (vcan0, can0, ...).
//
//   send:    never blocks. When the kernel queue is full (ENOBUFS, EAGAIN) the frame is parked
//            in a one-slot-per-identifier table: a newer frame with the same identifier replaces
//            the parked one (a stale cyclic frame is replaced, not queued); parked frames go out
//            first on the next send/service. ENETDOWN -> kNetworkDown. ENODEV/ENXIO or an
//            interface whose index vanished -> kGone: the socket is closed and service()
//            reopens it when the interface is back (up again).
//   receive: kWouldBlock when nothing is pending. A CAN error frame (linux/can/error.h) is
//            counted by class and answered as kError (last_error_class() says which); it also
//            moves bus_state(): CAN_ERR_BUSOFF -> kBusOff, CAN_ERR_RESTARTED -> kErrorActive,
//            CAN_ERR_CRTL by data[1]: RX/TX passive -> kErrorPassive, RX/TX warning ->
//            kErrorWarning, CAN_ERR_CRTL_ACTIVE -> kErrorActive. Other classes (protocol
//            violation, ACK, lost arbitration, transceiver, ...) are counted, the state kept.
//            A reopen starts at kErrorActive (a new binding knows nothing of the old errors).
//
// Every system call goes through SocketCanOps, so tests inject each error without a kernel
// that has CAN (these machines have none; docs/hil.md); hil.can_errframes sends real error
// frames on vcan inside User-Mode Linux.

#include <array>
#include <cstddef>
#include <cstdint>

#include "ffdrive/hal/hal.hpp"

namespace ffdrive::hal {

// The system calls the port uses; results are >= 0 or -errno.
class SocketCanOps {
 public:
  virtual ~SocketCanOps() = default;
  // socket(PF_CAN, SOCK_RAW|SOCK_NONBLOCK, CAN_RAW), CAN FD + error frames on, bind to ifname.
  virtual int open_bound(const char* ifname) = 0;
  virtual long write(int fd, const void* buf, std::size_t len) = 0;
  virtual long read(int fd, void* buf, std::size_t len) = 0;
  virtual void close(int fd) = 0;
  virtual unsigned if_index(const char* ifname) = 0;  // 0: no such interface
  virtual bool if_up(const char* ifname) = 0;
};

SocketCanOps& system_socketcan_ops();

struct SocketCanStats {
  std::uint64_t sent = 0, received = 0;
  std::uint64_t parked = 0;    // frames parked on a full queue
  std::uint64_t replaced = 0;  // parked frames replaced by a newer one of the same id
  std::uint64_t dropped = 0;   // parked frames dropped: more identifiers parked than slots
  std::uint64_t buffer_full = 0, would_block = 0, network_down = 0, gone = 0, other_errors = 0;
  std::uint64_t error_frames = 0;
  // Error frames by class bit (one frame may carry several classes).
  std::uint64_t err_tx_timeout = 0;        // CAN_ERR_TX_TIMEOUT
  std::uint64_t err_lost_arbitration = 0;  // CAN_ERR_LOSTARB
  std::uint64_t err_controller = 0;        // CAN_ERR_CRTL
  std::uint64_t err_protocol = 0;          // CAN_ERR_PROT
  std::uint64_t err_transceiver = 0;       // CAN_ERR_TRX
  std::uint64_t err_ack = 0;               // CAN_ERR_ACK
  std::uint64_t bus_off = 0;               // CAN_ERR_BUSOFF
  std::uint64_t err_bus_error = 0;         // CAN_ERR_BUSERROR
  std::uint64_t err_restarted = 0;         // CAN_ERR_RESTARTED
  std::uint64_t err_other = 0;             // frames with none of the classes above
  // Bus state changes, by the state entered.
  std::uint64_t state_changes = 0;
  std::uint64_t to_error_active = 0, to_error_warning = 0, to_error_passive = 0, to_bus_off = 0;
  std::uint64_t reopens = 0;
};

class SocketCanPort final : public CanPort {
 public:
  static constexpr std::size_t kParkSlots = 16;  // distinct identifiers parked at once

  explicit SocketCanPort(const char* ifname, SocketCanOps& ops = system_socketcan_ops());
  ~SocketCanPort();
  SocketCanPort(const SocketCanPort&) = delete;
  SocketCanPort& operator=(const SocketCanPort&) = delete;

  // Opens the socket; false (and status()/last_errno() say why) when it cannot.
  bool open();
  CanStatus send(const CanFrame& frame) override;
  CanStatus receive(CanFrame& frame) override;
  // Outside the tick: retries parked frames, notices a vanished interface, reopens it when it
  // is back. Returns the port's state (kOk when open and nothing is parked).
  CanStatus service();

  bool is_open() const { return fd_ >= 0; }
  int fd() const { return fd_; }  // for poll(); -1 while closed
  CanStatus status() const { return status_; }
  int last_errno() const { return last_errno_; }
  std::uint32_t last_error_class() const { return last_error_class_; }
  CanBusState bus_state() const override { return bus_state_; }
  std::size_t parked() const;
  const SocketCanStats& stats() const { return stats_; }
  const char* ifname() const { return ifname_.data(); }

 private:
  CanStatus write_now(const CanFrame& frame);
  CanStatus from_errno(int err);
  void park(const CanFrame& frame);
  CanStatus flush_parked();
  void mark_gone();
  void on_error_frame(std::uint32_t can_id, const std::uint8_t* data);
  void set_bus_state(CanBusState s);

  SocketCanOps& ops_;
  std::array<char, 32> ifname_{};
  int fd_ = -1;
  unsigned ifindex_ = 0;
  CanStatus status_ = CanStatus::kGone;
  int last_errno_ = 0;
  std::uint32_t last_error_class_ = 0;
  CanBusState bus_state_ = CanBusState::kErrorActive;
  struct Slot {
    bool used = false;
    std::uint64_t order = 0;  // parking order: the oldest goes out first
    CanFrame frame;
  };
  std::array<Slot, kParkSlots> parked_{};
  std::uint64_t park_order_ = 0;
  SocketCanStats stats_;
};

const char* to_string(CanStatus s);

}  // namespace ffdrive::hal
