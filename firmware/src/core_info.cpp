// Out-of-line identity of the core library (the rest of the core is mostly templates).
#include "ffdrive/version.hpp"

namespace ffdrive {

std::uint32_t core_version() {
  return (static_cast<std::uint32_t>(kVersionMajor) << 16) | kVersionMinor;
}

}  // namespace ffdrive
