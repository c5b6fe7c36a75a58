#pragma once
// Shared pieces of the libFuzzer harnesses: a checked assertion that aborts (libFuzzer records
// the input as a crash), a byte reader that never reads past the input, and the frame
// comparisons the re-encode invariants use.

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>

#include "ffdrive/can/protocol.hpp"

// Aborts with the failed condition: an invariant broken by some input is a crash to libFuzzer.
#define FUZZ_CHECK(cond)                                                                \
  do {                                                                                  \
    if (!(cond)) {                                                                      \
      std::fprintf(stderr, "%s:%d: invariant failed: %s\n", __FILE__, __LINE__, #cond); \
      std::abort();                                                                     \
    }                                                                                   \
  } while (0)

namespace ffdrive::fuzz {

// Consumes the fuzzer's input front to back; past the end every read answers 0.
class Reader {
 public:
  Reader(const std::uint8_t* data, std::size_t size) : data_(data), size_(size) {}
  bool empty() const { return pos_ >= size_; }
  std::size_t left() const { return empty() ? 0 : size_ - pos_; }
  std::uint8_t u8() { return empty() ? std::uint8_t{0} : data_[pos_++]; }
  std::uint16_t u16() {
    const std::uint16_t lo = u8();
    return static_cast<std::uint16_t>(lo | (u8() << 8));
  }
  std::uint32_t u32() {
    const std::uint32_t lo = u16();
    return lo | (static_cast<std::uint32_t>(u16()) << 16);
  }

 private:
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
};

// Identifiers of the protocol (and a few neighbours), so most inputs hit a real decoder.
inline constexpr std::uint32_t kIds[] = {can::kNmtId,
                                         can::kSyncId,
                                         can::emcy_id(can::kDriveNode),
                                         can::emcy_id(can::kFirmwareNode),
                                         can::kDriveFeedbackId,
                                         can::kDriveCommandId,
                                         can::kFwStatusId,
                                         can::kFwCommandId,
                                         can::kFwReplyId,
                                         can::heartbeat_id(can::kDriveNode),
                                         can::heartbeat_id(can::kFirmwareNode),
                                         0x182u,
                                         0x611u,
                                         0x7FFu};
inline constexpr std::size_t kNumIds = sizeof(kIds) / sizeof(kIds[0]);

// A frame as a bus delivers it: [selector][format][payload...]. Selector below 0xE0 picks a
// protocol identifier, above it the next byte completes a raw 11-bit identifier. Format: bit 7
// CAN FD, low 7 bits the length (64 at most; classic frames up to 64 too, so the decoders' own
// length checks are exercised). Payload bytes past the length stay 0, as SocketCAN gives them.
inline can::Frame read_frame(Reader& in) {
  can::Frame f;
  const std::uint8_t sel = in.u8();
  if (sel < 0xE0u) {
    f.id = kIds[sel % kNumIds];
  } else {
    f.id = (static_cast<std::uint32_t>(sel & 0x07u) << 8) | in.u8();
  }
  const std::uint8_t fmt = in.u8();
  f.fd = (fmt & 0x80u) != 0u;
  const std::uint8_t len = static_cast<std::uint8_t>(fmt & 0x7Fu);
  f.len = len > 64u ? std::uint8_t{64} : len;
  for (std::size_t i = 0; i < f.len; ++i)
    f.data[i] = in.u8();
  return f;
}

// Same identifier, length and bytes; the FD flag only where the frame type requires FD (the
// classic types accept an FD frame of their length and re-encode it as classic).
inline bool same_frame(const can::Frame& a, const can::Frame& b, bool compare_fd) {
  if (a.id != b.id || a.len != b.len || (compare_fd && a.fd != b.fd))
    return false;
  for (std::size_t i = 0; i < a.data.size(); ++i) {
    if (a.data[i] != b.data[i])
      return false;
  }
  return true;
}

template <typename V>
bool all_finite(const V& v) {
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    if (!std::isfinite(static_cast<double>(v(i))))
      return false;
  }
  return true;
}

}  // namespace ffdrive::fuzz
