#pragma once
// The CAN controller's state as a node reports it (docs/protocol.md, "Bus state"), and the
// conversion between the HAL's frame and the codec's. Used by the firmware node and by the
// host's drive node alike.
//
// Error frames are not protocol frames: a receive() answering kError is counted and skipped,
// never handled and never fed to a watchdog. After each error frame and after each read of the
// port, the node compares the port's bus_state() with the last one it saw and reports a change
// with one EMCY (CiA 301):
//   -> error-warning           0x8100 communication, error register 0x11
//   -> error-passive           0x8120 CAN in error passive mode, 0x11
//   -> bus-off                 none: a node in bus-off cannot transmit (its 0x8140 follows)
//   bus-off -> any             0x8140 recovered from bus-off, register per the new state
//   warning/passive -> active  0x0000 error reset / no error, register 0x00
// The EMCY's frame_id field carries the state entered (0 active .. 3 bus-off), count the
// transitions so far. Neither node latches a fault on it: if frames really stop, the
// firmware's feedback watchdog latches kWatchdog (category 1) and the drive's command timeout
// removes torque.

#include <cstdint>

#include "ffdrive/can/codec.hpp"
#include "ffdrive/hal/hal.hpp"

namespace ffdrive::node {

constexpr can::Frame from_hal(const hal::CanFrame& f) {
  can::Frame c;
  c.id = f.id;
  c.len = f.len;
  c.fd = f.fd;
  c.data = f.data;
  return c;
}
constexpr hal::CanFrame to_hal(const can::Frame& f) {
  hal::CanFrame h;
  h.id = f.id;
  h.len = f.len;
  h.fd = f.fd;
  h.data = f.data;
  return h;
}

struct BusStateStats {
  std::uint32_t rx_errors = 0;     // receive() answered kError: error frames, never handled
  std::uint32_t error_bursts = 0;  // reads cut short by kMaxErrorsPerRead (an error storm)
  std::uint32_t transitions = 0;   // bus state changes seen
  std::uint32_t to_error_active = 0, to_error_warning = 0, to_error_passive = 0, to_bus_off = 0;
  std::uint32_t emcy_sent = 0;  // bus-state EMCYs accepted by the port
};

// The EMCY for a change from -> to; false when none is sent (entering bus-off).
constexpr bool bus_state_emcy(hal::CanBusState from, hal::CanBusState to, std::uint32_t transitions,
                              can::Emcy& out) {
  out = can::Emcy{};
  out.frame_id = static_cast<std::uint16_t>(to);
  out.count = static_cast<std::uint16_t>(transitions > 0xFFFFu ? 0xFFFFu : transitions);
  // Register 0x1001 as it stands after the change: generic + communication while not active.
  out.error_register = to == hal::CanBusState::kErrorActive ? 0x00 : 0x11;
  if (from == to)
    return false;
  if (from == hal::CanBusState::kBusOff) {
    out.error_code = can::kEmcyBusOffRecovered;
    return true;
  }
  switch (to) {
    case hal::CanBusState::kErrorActive:
      out.error_code = can::kEmcyNoError;
      return true;
    case hal::CanBusState::kErrorWarning:
      out.error_code = can::kEmcyCommunication;
      return true;
    case hal::CanBusState::kErrorPassive:
      out.error_code = can::kEmcyCanPassive;
      return true;
    case hal::CanBusState::kBusOff:
      return false;  // off the bus: nothing can be sent; 0x8140 follows the recovery
  }
  return false;
}

class BusStateMonitor {
 public:
  // An error storm must not hold a tick: at most this many kError answers per read of the
  // port; the rest stay queued for the next one.
  static constexpr int kMaxErrorsPerRead = 64;

  // Reads every pending frame: handle(frame) for each kOk; kError counted and skipped; stops
  // on kWouldBlock, kBufferFull, kNetworkDown or kGone. The port's bus state is compared after
  // each error frame (on SocketCAN only they move it, so two changes read in one go are not
  // merged into one) and once more at the end; emit(emcy) for each change that sends one.
  // Returns the protocol frames handled. Bounded by the port's receive queue and
  // kMaxErrorsPerRead.
  template <typename Handle, typename Emit>
  int read_all(hal::CanPort& port, BusStateStats& stats, Handle&& handle, Emit&& emit) {
    int n = 0, errors = 0;
    hal::CanFrame h;
    bool more = true;
    while (more) {
      switch (port.receive(h)) {
        case hal::CanStatus::kOk:
          handle(from_hal(h));
          ++n;
          break;
        case hal::CanStatus::kError:
          ++stats.rx_errors;
          check(port, stats, emit);
          if (++errors >= kMaxErrorsPerRead) {
            ++stats.error_bursts;
            more = false;
          }
          break;
        case hal::CanStatus::kWouldBlock:
        case hal::CanStatus::kBufferFull:
        case hal::CanStatus::kNetworkDown:
        case hal::CanStatus::kGone:
          more = false;
          break;
      }
    }
    check(port, stats, emit);
    return n;
  }

  // Compares the port's state with the last one seen: on a change counts it into `stats` and
  // fills `emcy` with what to send; true when an EMCY is to go out.
  bool update(hal::CanBusState now, BusStateStats& stats, can::Emcy& emcy) {
    if (now == state_)
      return false;
    const hal::CanBusState from = state_;
    state_ = now;
    ++stats.transitions;
    switch (now) {
      case hal::CanBusState::kErrorActive:
        ++stats.to_error_active;
        break;
      case hal::CanBusState::kErrorWarning:
        ++stats.to_error_warning;
        break;
      case hal::CanBusState::kErrorPassive:
        ++stats.to_error_passive;
        break;
      case hal::CanBusState::kBusOff:
        ++stats.to_bus_off;
        break;
    }
    return bus_state_emcy(from, now, stats.transitions, emcy);
  }

  hal::CanBusState state() const { return state_; }
  bool error_active() const { return state_ == hal::CanBusState::kErrorActive; }

 private:
  template <typename Emit>
  void check(const hal::CanPort& port, BusStateStats& stats, Emit& emit) {
    can::Emcy e;
    if (update(port.bus_state(), stats, e))
      emit(e);
  }

  hal::CanBusState state_ = hal::CanBusState::kErrorActive;
};

}  // namespace ffdrive::node
