#pragma once
// The HAL: what the firmware needs from hardware, in two weights.
//
// The 1 ms path is a compile-time seam: the control loop is a template on a type that models
// `TickHal`, so the target pays no virtual call in the ISR. Slow peripherals (CAN, log, clock)
// are small virtual interfaces used outside the tick (the event log's sink too: the CAN node
// posts to it at the end of a tick, firmware/include/ffdrive/node/).
//
// Implementations: hal/host (in-process, for the simulator and tests; SocketCAN comes with the
// CAN work) and hal/target/mps2 (the MCU image under QEMU).

#include <array>
#include <concepts>
#include <cstddef>
#include <cstdint>

#include "ffdrive/types.hpp"

namespace ffdrive::hal {

// Raw motor-side encoder counters as the drives latch them: wrapping unsigned 32-bit.
using EncoderRaw = std::array<std::uint32_t, kNumJoints>;
// Motor torque commands in N·m (motor side, before the gear), as sent to the current loops.
using MotorTorque = std::array<float, kNumJoints>;

// The 1 ms path. Every call is bounded, non-blocking and allocation-free.
template <typename H>
concept TickHal = requires(H& h, EncoderRaw& raw, const MotorTorque& torque, bool on) {
  { h.read_encoders(raw) } -> std::same_as<bool>;  // false: the read itself failed
  { h.write_motor_torque(torque) } -> std::same_as<void>;
  { h.set_power_stage(on) } -> std::same_as<void>;     // the enable/fault output
  { h.cycle_count() } -> std::same_as<std::uint32_t>;  // free-running, for stage timers
};

// Slow peripherals. The interfaces are used through references and never owned (or deleted)
// through a base pointer: their destructors are protected and not virtual, so no vtable carries
// a deleting destructor, which would pull operator delete (the heap) into an MCU image.
class Clock {
 public:
  virtual std::uint64_t monotonic_ns() = 0;

 protected:
  ~Clock() = default;
};

class Log {
 public:
  virtual void write(const char* line) = 0;  // one line, no newline needed

 protected:
  ~Log() = default;
};

// One entry of a node's event log, fixed size: the code (defined by the node that posts it,
// e.g. node::EventCode), the tick it happened in and two arguments. The node never formats
// text: a sink stores the entry (a ring on the MCU, drained outside the tick) or turns it into
// a line (the host, through a Log).
inline constexpr std::size_t kEventArgs = 2;
struct Event {
  std::uint16_t code = 0;
  std::uint32_t tick = 0;
  std::array<std::uint32_t, kEventArgs> args{};
};

class EventSink {
 public:
  virtual void post(const Event& event) = 0;  // bounded, never blocks, never allocates

 protected:
  ~EventSink() = default;
};

// A CAN (FD) frame as the bus carries it.
struct CanFrame {
  std::uint32_t id = 0;  // 11-bit standard identifier
  std::uint8_t len = 0;  // payload bytes (0..64)
  bool fd = false;       // CAN FD frame (bit-rate switched)
  std::array<std::uint8_t, 64> data{};
};

// kError from receive(): nothing for the protocol was read (a CAN error frame, a malformed
// read); more frames may be pending behind it.
enum class CanStatus : std::uint8_t { kOk, kWouldBlock, kBufferFull, kNetworkDown, kGone, kError };

// The CAN controller's fault confinement state (ISO 11898-1): error counters below 96, at or
// above 96 (warning), at or above 128 (passive: no active error flags), bus-off (TEC > 255:
// off the bus until restarted).
enum class CanBusState : std::uint8_t { kErrorActive, kErrorWarning, kErrorPassive, kBusOff };

class CanPort {
 public:
  virtual CanStatus send(const CanFrame& frame) = 0;  // never blocks
  virtual CanStatus receive(CanFrame& frame) = 0;     // kWouldBlock when nothing is pending
  // The state as the port last learnt it; a port that cannot tell (the in-memory bus) is
  // always error-active.
  virtual CanBusState bus_state() const { return CanBusState::kErrorActive; }

 protected:
  ~CanPort() = default;
};

constexpr const char* to_string(CanBusState s) {
  switch (s) {
    case CanBusState::kErrorActive:
      return "error-active";
    case CanBusState::kErrorWarning:
      return "error-warning";
    case CanBusState::kErrorPassive:
      return "error-passive";
    case CanBusState::kBusOff:
      return "bus-off";
  }
  return "?";
}

}  // namespace ffdrive::hal
