#pragma once
// Fault codes: one bit each, so a status word can carry every active cause at once. The stop
// category (IEC 60204-1) each fault triggers is part of its definition, here, in one place.

#include <cstddef>
#include <cstdint>

namespace ffdrive::control {

enum class Fault : std::uint32_t {
  kNone = 0,
  kEncoderInvalid = 1u << 0,    // implausible encoder reading (spike, stuck) or not yet read
  kNonFinite = 1u << 1,         // a NaN/Inf reached a torque or reference
  kFollowingError = 1u << 2,    // |q* − q| above its bound
  kQueueUnderflow = 1u << 3,    // tracking ran out of reference points before the last one
  kReferenceInvalid = 1u << 4,  // a queued point outside Table 1 or jumping more than v_max·T
  kPositionLimit = 1u << 5,     // measured joint outside Table 1 (with margin)
  kVelocityLimit = 1u << 6,     // measured joint speed above its limit
  kWatchdog = 1u << 7,          // no valid cyclic feedback/command for the timeout
  kTickOverrun = 1u << 8,       // the tick took longer than its budget (counted, not latched)
  kDriveFault = 1u << 9,        // a drive removed torque on its own (its fault / timeout bit)
};

constexpr std::uint32_t bits(Fault f) {
  return static_cast<std::uint32_t>(f);
}

// The fault bits in use are 0 .. kNumFaultBits − 1, kDriveFault the highest: whatever is
// indexed by fault bit is sized from this (to_string below names every bit and none beyond).
inline constexpr std::size_t kNumFaultBits = 10;
static_assert(bits(Fault::kDriveFault) == 1u << (kNumFaultBits - 1));

// IEC 60204-1 stop categories.
enum class StopCategory : std::uint8_t {
  kCat0,  // torque removed at once
  kCat1,  // controlled stop, then torque off
  kCat2,  // controlled stop, torque kept (hold)
};

constexpr StopCategory stop_category(Fault f) {
  switch (f) {
    case Fault::kNone:
      return StopCategory::kCat2;
    case Fault::kEncoderInvalid:  // no trustworthy position: nothing to hold against
    case Fault::kNonFinite:       // the torque computation itself is broken
      return StopCategory::kCat0;
    case Fault::kFollowingError:  // blocked or overloaded joint: hold with G(q) + damping, then off
    case Fault::kQueueUnderflow:
    case Fault::kReferenceInvalid:
    case Fault::kPositionLimit:
    case Fault::kVelocityLimit:
    case Fault::kWatchdog:
    case Fault::kDriveFault:  // the firmware resets the drive and holds; torque off if it persists
      return StopCategory::kCat1;
    case Fault::kTickOverrun:
      return StopCategory::kCat2;
  }
  return StopCategory::kCat0;
}

// Whether any of the fault bits asks for a category-0 stop (torque removed at once).
constexpr bool any_category0(std::uint32_t fault_bits) {
  for (std::uint32_t b = 1; b != 0u; b <<= 1) {
    if ((fault_bits & b) != 0u && stop_category(static_cast<Fault>(b)) == StopCategory::kCat0)
      return true;
  }
  return false;
}

constexpr const char* to_string(Fault f) {
  switch (f) {
    case Fault::kNone:
      return "none";
    case Fault::kEncoderInvalid:
      return "encoder invalid";
    case Fault::kNonFinite:
      return "non-finite value";
    case Fault::kFollowingError:
      return "following error";
    case Fault::kQueueUnderflow:
      return "reference queue underflow";
    case Fault::kReferenceInvalid:
      return "reference point invalid";
    case Fault::kPositionLimit:
      return "position limit";
    case Fault::kVelocityLimit:
      return "velocity limit";
    case Fault::kWatchdog:
      return "watchdog";
    case Fault::kTickOverrun:
      return "tick overrun";
    case Fault::kDriveFault:
      return "drive fault";
  }
  return "?";
}

// A fault added above kDriveFault must move kNumFaultBits.
static_assert(to_string(static_cast<Fault>(1u << kNumFaultBits))[0] == '?');

}  // namespace ffdrive::control
