#pragma once
// CAN frames over a byte stream (the MPS2 board's UART, which QEMU connects to a host program;
// docs/protocol.md, "CAN frames over the UART"). One frame on the wire:
//
//   0x00 | COBS( len | id_lo | id_hi | flags | data[len] | crc_lo | crc_hi )
//
//   len    payload bytes: 0..8 classic, 0..8/12/16/20/24/32/48/64 FD
//   id     11-bit identifier, little-endian; bits 11..15 zero
//   flags  bit 0: CAN FD; bits 1..7 zero (reserved)
//   crc    CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor) over
//          len..data, little-endian
//
// Why COBS (consistent overhead byte stuffing) and not escape-byte stuffing: the overhead is
// bounded by one byte per 254, so every frame, whatever its bytes, fits a fixed 72-byte slot
// (kMaxEncodedBytes) and a sender can tell before it writes whether a frame fits its queue;
// escape stuffing can double a frame full of marker bytes. The marker 0x00 never occurs inside
// an encoded frame, so a receiver that lost its place restarts at the next 0x00.
//
// The marker leads the frame and the frame ends when the decoder has the 6 + len body bytes its
// length byte announced: the frame is delivered at its last byte (no wait for the next marker),
// and a frame cut short loses itself only (the next frame's marker starts afresh). A marker
// that directly follows another (an idle fill) is no frame and no drop.
//
// Bounded work per byte (the CRC one lookup in a 512-byte constexpr table), no heap, no
// exceptions.

#include <array>
#include <cstddef>
#include <cstdint>

#include "ffdrive/can/bus_load.hpp"
#include "ffdrive/hal/hal.hpp"

namespace ffdrive::node {

inline constexpr std::uint8_t kSerialMarker = 0x00;
inline constexpr std::uint8_t kSerialFlagFd = 0x01;
inline constexpr std::size_t kSerialHeaderBytes = 4;  // len, id_lo, id_hi, flags
inline constexpr std::size_t kSerialCrcBytes = 2;
inline constexpr std::size_t kSerialMaxPayload = 64;
inline constexpr std::size_t kSerialMaxBodyBytes =
    kSerialHeaderBytes + kSerialMaxPayload + kSerialCrcBytes;  // 70
// A body of at most 254 bytes takes one COBS overhead byte; plus the marker.
inline constexpr std::size_t kSerialMaxEncodedBytes = 1 + kSerialMaxBodyBytes + 1;  // 72

// One CRC-16/CCITT-FALSE step (MSB first) the long way, 8 shifts: builds the table, and the
// tests check the table against it.
constexpr std::uint16_t crc16_ccitt_update_bitwise(std::uint16_t crc, std::uint8_t byte) {
  crc = static_cast<std::uint16_t>(crc ^ (static_cast<std::uint16_t>(byte) << 8));
  for (int bit = 0; bit < 8; ++bit) {
    const bool msb = (crc & 0x8000u) != 0u;
    crc = static_cast<std::uint16_t>(crc << 1);
    if (msb)
      crc = static_cast<std::uint16_t>(crc ^ 0x1021u);
  }
  return crc;
}
inline constexpr std::array<std::uint16_t, 256> kCrc16Table = [] {
  std::array<std::uint16_t, 256> t{};
  for (std::size_t i = 0; i < t.size(); ++i)
    t[i] = crc16_ccitt_update_bitwise(0, static_cast<std::uint8_t>(i));
  return t;
}();
// One step by the table: every byte on the UART goes through this (some 120 per tick each
// way), where the 8 shifts cost about 40 instructions a byte on the M4F.
// crc16_ccitt("123456789") == 0x29B1.
constexpr std::uint16_t crc16_ccitt_update(std::uint16_t crc, std::uint8_t byte) {
  return static_cast<std::uint16_t>((crc << 8) ^ kCrc16Table[((crc >> 8) ^ byte) & 0xFFu]);
}
inline constexpr std::uint16_t kCrc16Init = 0xFFFFu;

constexpr std::uint16_t crc16_ccitt(const std::uint8_t* bytes, std::size_t n) {
  std::uint16_t crc = kCrc16Init;
  for (std::size_t i = 0; i < n; ++i)
    crc = crc16_ccitt_update(crc, bytes[i]);
  return crc;
}

// Whether a frame may travel: 11-bit identifier, a length CAN allows for its kind.
constexpr bool serial_frame_legal(const hal::CanFrame& f) {
  if (f.id > 0x7FFu)
    return false;
  return f.fd ? can::valid_fd_length(f.len) : f.len <= 8u;
}

// Bytes on the wire for a (legal) frame: marker, COBS overhead byte, body.
constexpr std::size_t serial_encoded_size(const hal::CanFrame& f) {
  return 1 + 1 + kSerialHeaderBytes + f.len + kSerialCrcBytes;
}

// Encodes `f` into out[0..n). Returns n (serial_encoded_size(f)), or 0 when the frame is not
// legal or `capacity` is too small; nothing is written then.
constexpr std::size_t encode_serial_frame(const hal::CanFrame& f, std::uint8_t* out,
                                          std::size_t capacity) {
  if (!serial_frame_legal(f) || capacity < serial_encoded_size(f))
    return 0;
  std::array<std::uint8_t, kSerialMaxBodyBytes> body{};
  std::size_t n = 0;
  body[n++] = f.len;
  body[n++] = static_cast<std::uint8_t>(f.id & 0xFFu);
  body[n++] = static_cast<std::uint8_t>(f.id >> 8);
  body[n++] = f.fd ? kSerialFlagFd : std::uint8_t{0};
  for (std::size_t i = 0; i < f.len; ++i)
    body[n++] = f.data[i];
  const std::uint16_t crc = crc16_ccitt(body.data(), n);
  body[n++] = static_cast<std::uint8_t>(crc & 0xFFu);
  body[n++] = static_cast<std::uint8_t>(crc >> 8);
  // COBS: each zero of the body becomes the distance to the next zero (or to the end), written
  // in the code byte that opens its run. A body is < 254 bytes, so a run never needs 0xFF.
  std::size_t w = 0;
  out[w++] = kSerialMarker;
  std::size_t code_at = w++;
  std::uint8_t code = 1;
  for (std::size_t i = 0; i < n; ++i) {
    if (body[i] == 0u) {
      out[code_at] = code;
      code_at = w++;
      code = 1;
    } else {
      out[w++] = body[i];
      ++code;
    }
  }
  out[code_at] = code;
  return w;
}

// What the decoder dropped, by reason. Frames and bytes counted once each.
struct SerialDecodeStats {
  std::uint32_t frames = 0;         // delivered
  std::uint32_t truncated = 0;      // a marker came before the frame was complete
  std::uint32_t bad_length = 0;     // length byte above 64, or above 8 for a classic frame
  std::uint32_t bad_fd_length = 0;  // FD frame with a length CAN FD has no DLC for (9..11, ...)
  std::uint32_t bad_header = 0;     // identifier above 0x7FF or reserved flag bits set
  std::uint32_t overlong = 0;       // a COBS run reaching past the length the frame announced
  std::uint32_t bad_check = 0;      // CRC mismatch
  std::uint32_t garbage_bytes = 0;  // bytes outside any frame (before a marker), not frames
  std::uint32_t dropped_frames() const {
    return truncated + bad_length + bad_fd_length + bad_header + overlong + bad_check;
  }
};

enum class SerialDrop : std::uint8_t {
  kTruncated,
  kBadLength,
  kBadFdLength,
  kBadHeader,
  kOverlong,
  kBadCheck,
};

// Streaming decoder: feed it the received bytes one at a time.
class SerialFrameDecoder {
 public:
  // One byte in. True when it completed a valid frame, which is then in `out` (and only then is
  // `out` written).
  bool feed(std::uint8_t byte, hal::CanFrame& out) {
    if (byte == kSerialMarker) {
      if (in_frame_ && consumed_ > 0)
        drop(SerialDrop::kTruncated);
      start();
      return false;
    }
    if (!in_frame_) {
      ++stats_.garbage_bytes;
      return false;
    }
    ++consumed_;
    if (run_left_ > 0) {
      --run_left_;
      return take(byte, out);
    }
    // A code byte: the zero the previous run implied comes first (none before the first run),
    // then `byte - 1` literal bytes.
    const std::size_t run = static_cast<std::size_t>(byte) - 1u;
    const std::size_t pending_zero = zero_pending_ ? 1u : 0u;
    if (have_ + pending_zero + run > expected_) {
      drop(SerialDrop::kOverlong);
      return false;
    }
    run_left_ = run;
    zero_pending_ = true;  // a body is < 254 bytes: every run ends in a zero or in the end
    if (pending_zero != 0u && take(0u, out))
      return true;
    return false;
  }

  const SerialDecodeStats& stats() const { return stats_; }
  // Back to hunting for a marker; the counters stay.
  void reset() { in_frame_ = false; }

 private:
  void start() {
    in_frame_ = true;
    consumed_ = 0;
    have_ = 0;
    run_left_ = 0;
    zero_pending_ = false;
    expected_ = kSerialMaxBodyBytes;  // until the length byte is in
    crc_ = kCrc16Init;
  }

  void drop(SerialDrop why) {
    switch (why) {
      case SerialDrop::kTruncated:
        ++stats_.truncated;
        break;
      case SerialDrop::kBadLength:
        ++stats_.bad_length;
        break;
      case SerialDrop::kBadFdLength:
        ++stats_.bad_fd_length;
        break;
      case SerialDrop::kBadHeader:
        ++stats_.bad_header;
        break;
      case SerialDrop::kOverlong:
        ++stats_.overlong;
        break;
      case SerialDrop::kBadCheck:
        ++stats_.bad_check;
        break;
    }
    in_frame_ = false;  // the rest up to the next marker is garbage
  }

  // One body byte. Checks each field as soon as it is complete.
  bool take(std::uint8_t b, hal::CanFrame& out) {
    const std::size_t at = have_++;
    const std::size_t crc_at = expected_ - kSerialCrcBytes;
    if (at < crc_at)
      crc_ = crc16_ccitt_update(crc_, b);
    if (at == 0) {
      if (b > kSerialMaxPayload) {
        drop(SerialDrop::kBadLength);
        return false;
      }
      frame_.len = b;
      expected_ = kSerialHeaderBytes + b + kSerialCrcBytes;
    } else if (at == 1) {
      frame_.id = b;
    } else if (at == 2) {
      frame_.id |= static_cast<std::uint32_t>(b) << 8;
    } else if (at == 3) {
      frame_.fd = (b & kSerialFlagFd) != 0u;
      if (frame_.id > 0x7FFu || (b & ~kSerialFlagFd) != 0u) {
        drop(SerialDrop::kBadHeader);
        return false;
      }
      if (!frame_.fd && frame_.len > 8u) {
        drop(SerialDrop::kBadLength);
        return false;
      }
      if (frame_.fd && !can::valid_fd_length(frame_.len)) {
        drop(SerialDrop::kBadFdLength);
        return false;
      }
      frame_.data = {};
    } else if (at < crc_at) {
      frame_.data[at - kSerialHeaderBytes] = b;
    } else if (at == crc_at) {
      crc_rx_ = b;
    } else {
      crc_rx_ = static_cast<std::uint16_t>(crc_rx_ | (static_cast<std::uint16_t>(b) << 8));
      // The last body byte: the run that carried it must end here too (checked at each code
      // byte for the runs before it).
      if (run_left_ != 0) {
        drop(SerialDrop::kOverlong);
        return false;
      }
      if (crc_rx_ != crc_) {
        drop(SerialDrop::kBadCheck);
        return false;
      }
      in_frame_ = false;
      ++stats_.frames;
      out = frame_;
      return true;
    }
    return false;
  }

  SerialDecodeStats stats_;
  hal::CanFrame frame_;
  bool in_frame_ = false;                       // false: hunting for a marker
  bool zero_pending_ = false;                   // the current run ends in an implied zero
  std::size_t consumed_ = 0;                    // encoded bytes since the marker
  std::size_t have_ = 0;                        // body bytes decoded
  std::size_t expected_ = kSerialMaxBodyBytes;  // body bytes of this frame
  std::size_t run_left_ = 0;                    // literal bytes left in the current run
  std::uint16_t crc_ = kCrc16Init;
  std::uint16_t crc_rx_ = 0;
};

}  // namespace ffdrive::node
