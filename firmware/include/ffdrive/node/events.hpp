#pragma once
// The firmware node's event log: what a field engineer looks for, one entry per event, posted
// to a hal::EventSink at the end of the tick it happened in. The node formats no text; the
// codes and their arguments are defined here, and a sink either keeps the entries (EventBuffer:
// fixed storage, the oldest overwritten, losses counted) or turns each into a line (the host).

#include <array>
#include <cstddef>
#include <cstdint>

#include "ffdrive/hal/hal.hpp"

namespace ffdrive::node {

enum class EventCode : std::uint16_t {
  kFaultLatched = 1,    // args: the fault's bit (control::Fault), the active fault bits
  kFaultsCleared = 2,   // args: control::State after the clear
  kFaultTorqueOff = 3,  // the fault reaction ends in torque off; args: the active fault bits
  kQuickStopBegin = 4,  // blind hold: the quick stop handed to the drive (feedback missing)
  kQuickStopEnd = 5,    // the firmware's commands apply again
  kBusState = 6,        // the CAN bus state changed; args: hal::CanBusState entered
};
inline constexpr std::uint16_t kMaxEventCode = 6;

constexpr const char* to_string(EventCode c) {
  switch (c) {
    case EventCode::kFaultLatched:
      return "fault latched";
    case EventCode::kFaultsCleared:
      return "faults cleared";
    case EventCode::kFaultTorqueOff:
      return "fault reaction ends in torque off";
    case EventCode::kQuickStopBegin:
      return "quick stop handed to the drive";
    case EventCode::kQuickStopEnd:
      return "quick stop ended";
    case EventCode::kBusState:
      return "CAN bus state";
  }
  return "?";
}

constexpr bool event_code_defined(std::uint16_t c) {
  return c >= 1u && c <= kMaxEventCode;
}

constexpr hal::Event make_event(EventCode c, std::uint32_t tick, std::uint32_t a0 = 0,
                                std::uint32_t a1 = 0) {
  hal::Event e;
  e.code = static_cast<std::uint16_t>(c);
  e.tick = tick;
  e.args = {a0, a1};
  return e;
}

// A sink with fixed storage for the MCU: the last kCapacity events, read out (and removed)
// outside the tick with pop(); an event that finds the buffer full overwrites the oldest and is
// counted in overwritten().
template <std::size_t kCapacity>
class EventBuffer final : public hal::EventSink {
  static_assert(kCapacity > 0, "an event buffer holds at least one event");

 public:
  void post(const hal::Event& e) override {
    if (size_ == kCapacity) {
      head_ = (head_ + 1) % kCapacity;
      --size_;
      ++overwritten_;
    }
    slots_[(head_ + size_) % kCapacity] = e;
    ++size_;
  }
  bool pop(hal::Event& out) {
    if (size_ == 0)
      return false;
    out = slots_[head_];
    head_ = (head_ + 1) % kCapacity;
    --size_;
    return true;
  }
  std::size_t size() const { return size_; }
  std::uint32_t overwritten() const { return overwritten_; }

 private:
  std::array<hal::Event, kCapacity> slots_{};
  std::size_t head_ = 0, size_ = 0;
  std::uint32_t overwritten_ = 0;
};

}  // namespace ffdrive::node
