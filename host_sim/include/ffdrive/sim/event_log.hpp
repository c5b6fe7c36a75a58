#pragma once
// The firmware node's events as text (host only): each node::EventCode entry becomes the line
// a field engineer reads, "tick N: <message>", written to a hal::Log.

#include <cstddef>
#include <cstdio>

#include "ffdrive/control/faults.hpp"
#include "ffdrive/control/state_machine.hpp"
#include "ffdrive/hal/hal.hpp"
#include "ffdrive/node/events.hpp"

namespace ffdrive::sim {

// The message of one event, without its tick.
inline void format_event_message(const hal::Event& e, char* out, std::size_t size) {
  const auto a0 = e.args[0], a1 = e.args[1];
  if (node::event_code_defined(e.code)) {
    switch (static_cast<node::EventCode>(e.code)) {
      case node::EventCode::kFaultLatched: {
        const auto f = static_cast<control::Fault>(a0);
        std::snprintf(out, size, "fault latched: %s (stop category %d), active faults 0x%03x",
                      control::to_string(f), static_cast<int>(control::stop_category(f)),
                      static_cast<unsigned>(a1));
        return;
      }
      case node::EventCode::kFaultsCleared:
        std::snprintf(out, size, "faults cleared (state %s)",
                      control::to_string(static_cast<control::State>(a0)));
        return;
      case node::EventCode::kFaultTorqueOff:
        std::snprintf(out, size, "fault reaction ends in torque off (cause persists: 0x%03x)",
                      static_cast<unsigned>(a0));
        return;
      case node::EventCode::kQuickStopBegin:
        std::snprintf(out, size, "%s",
                      "blind hold: quick stop handed to the drive (feedback missing)");
        return;
      case node::EventCode::kQuickStopEnd:
        std::snprintf(out, size, "%s", "quick stop ended: the firmware's commands apply again");
        return;
      case node::EventCode::kBusState:
        std::snprintf(out, size, "CAN bus state: %s",
                      hal::to_string(static_cast<hal::CanBusState>(a0)));
        return;
    }
  }
  std::snprintf(out, size, "event %u (%u, %u)", static_cast<unsigned>(e.code),
                static_cast<unsigned>(a0), static_cast<unsigned>(a1));
}

// A sink that writes each event at once as "tick N: <message>" (nullptr log: nothing).
class EventLines final : public hal::EventSink {
 public:
  explicit EventLines(hal::Log* log = nullptr) : log_(log) {}
  void set_log(hal::Log* log) { log_ = log; }
  hal::Log* log() const { return log_; }
  void post(const hal::Event& e) override {
    if (log_ == nullptr)
      return;
    char msg[160];
    format_event_message(e, msg, sizeof msg);
    char line[192];
    std::snprintf(line, sizeof line, "tick %u: %s", static_cast<unsigned>(e.tick), msg);
    log_->write(line);
  }

 private:
  hal::Log* log_ = nullptr;
};

}  // namespace ffdrive::sim
