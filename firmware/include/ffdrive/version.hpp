#pragma once
// Build identity reported in the boot banner, the heartbeat and parameter files.

#include <cstdint>

namespace ffdrive {

inline constexpr std::uint16_t kVersionMajor = 0;
inline constexpr std::uint16_t kVersionMinor = 1;
inline constexpr const char* kProjectName = "ffdrive";

}  // namespace ffdrive

namespace ffdrive {
// (major << 16) | minor, as reported in the heartbeat.
std::uint32_t core_version();
}  // namespace ffdrive
