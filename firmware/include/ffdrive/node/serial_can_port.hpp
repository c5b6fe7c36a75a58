#pragma once
// A hal::CanPort over a byte stream (serial_frame.hpp's framing): the MCU board's CAN port when
// its only link to the CAN side is a UART (QEMU's MPS2 boards have no CAN controller; a host
// bridge puts the frames on SocketCAN, docs/hil.md).
//
//   send:    encodes the frame and hands it to the stream whole or not at all: kBufferFull when
//            the stream's TX queue has less room than the encoded frame (never blocks, never
//            writes part of a frame), kError for a frame CAN cannot carry (id, length).
//   receive: pulls bytes through the decoder until a frame completes (kOk) or no byte is
//            pending (kWouldBlock); at most kMaxBytesPerReceive bytes per call, so a call is
//            bounded even while bytes stream in (kWouldBlock then too: call again).
//
// One context sends and one context receives (each side of the stream is single-producer,
// single-consumer: the UART's rings).

#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>

#include "ffdrive/hal/hal.hpp"
#include "ffdrive/node/serial_frame.hpp"
#include "ffdrive/traj/spsc_ring.hpp"

namespace ffdrive::node {

// The byte transport under a SerialCanPort: a UART driver's two rings, a socket, a test pipe.
// Every call is bounded and never blocks.
class ByteStream {
 public:
  virtual std::size_t tx_space() const = 0;  // bytes write() takes now
  // Queues up to n bytes; returns how many it took (all of them when n <= tx_space()).
  virtual std::size_t write(const std::uint8_t* bytes, std::size_t n) = 0;
  virtual bool read(std::uint8_t& byte) = 0;  // false: nothing pending

 protected:
  ~ByteStream() = default;
};

// A ByteStream over two SPSC byte rings, the hand-over between a UART's interrupt handlers and
// the code that sends and receives frames: the RX handler pushes what the UART received
// (rx_push), the TX handler pulls what to transmit (tx_pop). After write() has queued bytes it
// calls `tx_kick` (when set): the driver starts an idle transmitter there (on the MPS2 board it
// pends the TX interrupt), since a UART raises its TX interrupt only when a byte has gone out.
// Capacities in bytes, powers of two; a TX ring of at least kSerialMaxEncodedBytes takes any
// frame while empty.
template <std::size_t RxBytes, std::size_t TxBytes>
class RingByteStream final : public ByteStream {
 public:
  using Kick = void (*)();
  explicit RingByteStream(Kick tx_kick = nullptr) : tx_kick_(tx_kick) {}

  // The frame side.
  std::size_t tx_space() const override { return tx_.free_slots(); }
  std::size_t write(const std::uint8_t* bytes, std::size_t n) override {
    std::size_t done = 0;
    while (done < n && tx_.push(bytes[done]) == traj::RingStatus::kOk)
      ++done;
    if (done > 0 && tx_kick_ != nullptr)
      tx_kick_();
    return done;
  }
  bool read(std::uint8_t& byte) override { return rx_.pop(byte) == traj::RingStatus::kOk; }

  // The interrupt side. rx_push: false when the ring is full (the byte is lost and counted).
  bool rx_push(std::uint8_t byte) {
    if (rx_.push(byte) == traj::RingStatus::kOk)
      return true;
    rx_lost_.fetch_add(1u, std::memory_order_relaxed);
    return false;
  }
  bool tx_pop(std::uint8_t& byte) { return tx_.pop(byte) == traj::RingStatus::kOk; }
  bool tx_pending() const { return !tx_.empty(); }
  bool rx_pending() const { return !rx_.empty(); }

  // Received bytes lost because the RX ring was full (the frame side read too slowly).
  std::uint32_t rx_lost() const { return rx_lost_.load(std::memory_order_relaxed); }

 private:
  traj::SpscRing<std::uint8_t, RxBytes> rx_;
  traj::SpscRing<std::uint8_t, TxBytes> tx_;
  Kick tx_kick_;
  std::atomic<std::uint32_t> rx_lost_{0};
};

struct SerialPortStats {
  std::uint32_t tx_frames = 0;   // frames queued whole on the stream
  std::uint32_t tx_full = 0;     // send() answered kBufferFull: the frame did not fit
  std::uint32_t tx_illegal = 0;  // send() answered kError: not a legal CAN frame
  std::uint32_t tx_short = 0;    // the stream took fewer bytes than it said it had room for
};

class SerialCanPort final : public hal::CanPort {
 public:
  // Two frames' worth of the largest encoding: a call never stalls a receiver for long.
  static constexpr std::size_t kMaxBytesPerReceive = 2 * kSerialMaxEncodedBytes;

  explicit SerialCanPort(ByteStream& stream) : stream_(stream) {}

  hal::CanStatus send(const hal::CanFrame& frame) override {
    if (!serial_frame_legal(frame)) {
      ++stats_.tx_illegal;
      return hal::CanStatus::kError;
    }
    std::array<std::uint8_t, kSerialMaxEncodedBytes> bytes{};
    const std::size_t n = encode_serial_frame(frame, bytes.data(), bytes.size());
    if (stream_.tx_space() < n) {
      ++stats_.tx_full;
      return hal::CanStatus::kBufferFull;
    }
    if (stream_.write(bytes.data(), n) != n) {
      // A stream that broke its promise has now sent part of a frame: the receiver drops it as
      // truncated at the next marker.
      ++stats_.tx_short;
      return hal::CanStatus::kError;
    }
    ++stats_.tx_frames;
    return hal::CanStatus::kOk;
  }

  hal::CanStatus receive(hal::CanFrame& frame) override {
    std::uint8_t b = 0;
    for (std::size_t i = 0; i < kMaxBytesPerReceive && stream_.read(b); ++i) {
      if (decoder_.feed(b, frame))
        return hal::CanStatus::kOk;
    }
    return hal::CanStatus::kWouldBlock;
  }

  const SerialPortStats& stats() const { return stats_; }
  const SerialDecodeStats& rx_stats() const { return decoder_.stats(); }

 private:
  ByteStream& stream_;
  SerialFrameDecoder decoder_;
  SerialPortStats stats_;
};

}  // namespace ffdrive::node
