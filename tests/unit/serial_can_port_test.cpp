// The CAN port over a byte stream (node/serial_can_port.hpp) on an in-memory byte pipe and on
// the SPSC byte rings a UART driver fills and drains: frames across in order, a full TX queue
// refused whole (never part of a frame), illegal frames refused, receive bounded per call, a
// stream that breaks its promise reported.
#include <gtest/gtest.h>

#include <cstdint>
#include <deque>
#include <random>
#include <vector>

#include "ffdrive/node/serial_can_port.hpp"

using namespace ffdrive;
using hal::CanStatus;
using node::SerialCanPort;

namespace {

// One direction of a byte pipe with a fixed capacity.
struct Fifo {
  std::size_t capacity = 4096;
  std::deque<std::uint8_t> bytes;
  std::size_t reads = 0;  // read() calls answered with a byte
};

// One end of a duplex pipe: writes go into `out`, reads come from `in`.
class PipeEnd final : public node::ByteStream {
 public:
  PipeEnd(Fifo& out, Fifo& in) : out_(out), in_(in) {}
  std::size_t tx_space() const override { return out_.capacity - out_.bytes.size(); }
  std::size_t write(const std::uint8_t* b, std::size_t n) override {
    std::size_t k = 0;
    for (; k < n && out_.bytes.size() < out_.capacity; ++k)
      out_.bytes.push_back(b[k]);
    return k;
  }
  bool read(std::uint8_t& b) override {
    if (in_.bytes.empty())
      return false;
    b = in_.bytes.front();
    in_.bytes.pop_front();
    ++in_.reads;
    return true;
  }

 private:
  Fifo& out_;
  Fifo& in_;
};

// A stream that claims room it does not have (takes only `takes` bytes of a write).
class LyingStream final : public node::ByteStream {
 public:
  std::size_t takes = 3;
  std::size_t tx_space() const override { return 1000; }
  std::size_t write(const std::uint8_t*, std::size_t n) override { return n < takes ? n : takes; }
  bool read(std::uint8_t&) override { return false; }
};

hal::CanFrame make_frame(std::uint32_t id, std::uint8_t len, bool fd, std::uint8_t fill) {
  hal::CanFrame f;
  f.id = id;
  f.len = len;
  f.fd = fd;
  for (std::size_t i = 0; i < len; ++i)
    f.data[i] = static_cast<std::uint8_t>(fill + i);
  return f;
}

bool same(const hal::CanFrame& a, const hal::CanFrame& b) {
  return a.id == b.id && a.len == b.len && a.fd == b.fd && a.data == b.data;
}

}  // namespace

TEST(SerialCanPort, FramesCrossThePipeInOrderBothWays) {
  Fifo ab, ba;
  PipeEnd a_end(ab, ba), b_end(ba, ab);
  SerialCanPort a(a_end), b(b_end);
  hal::CanPort& pa = a;  // used through the HAL's interface, as the node uses it
  hal::CanPort& pb = b;
  hal::CanFrame got;
  EXPECT_EQ(pb.receive(got), CanStatus::kWouldBlock);
  std::vector<hal::CanFrame> sent;
  for (std::uint8_t len = 0; len <= 8; ++len)
    sent.push_back(make_frame(0x180u + len, len, false, len));
  for (int n : {12, 16, 20, 24, 32, 48, 64}) {
    const auto len = static_cast<std::uint8_t>(n);
    sent.push_back(make_frame(0x600u + len, len, true, len));
  }
  for (const hal::CanFrame& f : sent) {
    ASSERT_EQ(pa.send(f), CanStatus::kOk);
    ASSERT_EQ(pb.send(f), CanStatus::kOk);
  }
  for (const hal::CanFrame& f : sent) {
    ASSERT_EQ(pb.receive(got), CanStatus::kOk);
    EXPECT_TRUE(same(got, f));
    ASSERT_EQ(pa.receive(got), CanStatus::kOk);
    EXPECT_TRUE(same(got, f));
  }
  EXPECT_EQ(pb.receive(got), CanStatus::kWouldBlock);
  EXPECT_EQ(a.stats().tx_frames, sent.size());
  EXPECT_EQ(b.rx_stats().frames, sent.size());
  EXPECT_EQ(b.rx_stats().dropped_frames(), 0u);
}

TEST(SerialCanPort, FullQueueRefusesTheWholeFrame) {
  Fifo ab, ba;
  const hal::CanFrame f = make_frame(0x181, 8, false, 1);
  const std::size_t size = node::serial_encoded_size(f);  // 16
  ab.capacity = 2 * size + size / 2;                      // room for two and a half
  PipeEnd a_end(ab, ba), b_end(ba, ab);
  SerialCanPort a(a_end), b(b_end);
  EXPECT_EQ(a.send(f), CanStatus::kOk);
  EXPECT_EQ(a.send(f), CanStatus::kOk);
  EXPECT_EQ(a.send(f), CanStatus::kBufferFull);
  EXPECT_EQ(ab.bytes.size(), 2 * size);  // nothing of the refused frame went in
  EXPECT_EQ(a.stats().tx_full, 1u);
  hal::CanFrame got;
  ASSERT_EQ(b.receive(got), CanStatus::kOk);
  EXPECT_EQ(a.send(f), CanStatus::kOk);  // room again
  ASSERT_EQ(b.receive(got), CanStatus::kOk);
  ASSERT_EQ(b.receive(got), CanStatus::kOk);
  EXPECT_EQ(b.receive(got), CanStatus::kWouldBlock);
  EXPECT_EQ(b.rx_stats().dropped_frames(), 0u);
  EXPECT_EQ(a.stats().tx_frames, 3u);
}

TEST(SerialCanPort, IllegalFramesAreRefused) {
  Fifo ab, ba;
  PipeEnd a_end(ab, ba);
  SerialCanPort a(a_end);
  EXPECT_EQ(a.send(make_frame(0x800, 1, false, 0)), CanStatus::kError);
  EXPECT_EQ(a.send(make_frame(0x100, 9, false, 0)), CanStatus::kError);
  EXPECT_EQ(a.send(make_frame(0x100, 40, true, 0)), CanStatus::kError);
  EXPECT_TRUE(ab.bytes.empty());
  EXPECT_EQ(a.stats().tx_illegal, 3u);
}

TEST(SerialCanPort, ReceiveReadsABoundedNumberOfBytesPerCall) {
  Fifo ab, ba;
  PipeEnd a_end(ab, ba), b_end(ba, ab);
  SerialCanPort a(a_end), b(b_end);
  // 1000 bytes of line noise (no marker) ahead of a frame.
  std::mt19937 rng(3);
  for (int i = 0; i < 1000; ++i)
    ab.bytes.push_back(static_cast<std::uint8_t>(1 + rng() % 255));
  const hal::CanFrame f = make_frame(0x222, 64, true, 9);
  ASSERT_EQ(a.send(f), CanStatus::kOk);
  hal::CanFrame got;
  int calls = 0;
  CanStatus st = CanStatus::kWouldBlock;
  while (st == CanStatus::kWouldBlock && calls < 100) {
    const std::size_t before = ab.reads;
    st = b.receive(got);
    EXPECT_LE(ab.reads - before, SerialCanPort::kMaxBytesPerReceive);
    ++calls;
  }
  ASSERT_EQ(st, CanStatus::kOk);
  EXPECT_TRUE(same(got, f));
  EXPECT_GT(calls, 1000 / static_cast<int>(SerialCanPort::kMaxBytesPerReceive));
  EXPECT_EQ(b.rx_stats().garbage_bytes, 1000u);
}

TEST(SerialCanPort, AStreamThatTakesPartOfAFrameIsReported) {
  LyingStream s;
  SerialCanPort p(s);
  EXPECT_EQ(p.send(make_frame(0x1, 8, false, 0)), CanStatus::kError);
  EXPECT_EQ(p.stats().tx_short, 1u);
  EXPECT_EQ(p.stats().tx_frames, 0u);
}

namespace {
int g_kicks = 0;
void count_kick() {
  ++g_kicks;
}
}  // namespace

TEST(RingByteStream, InterruptSideMovesBytesBetweenTwoPorts) {
  // Two boards' rings wired back to back by a "line" that moves what one TX handler pops into
  // the other RX handler's push, as two UARTs would.
  using Rings = node::RingByteStream<256, 128>;
  Rings ra(&count_kick), rb(&count_kick);
  SerialCanPort a(ra), b(rb);
  g_kicks = 0;
  const hal::CanFrame f = make_frame(0x333, 48, true, 7);
  ASSERT_EQ(a.send(f), CanStatus::kOk);
  EXPECT_EQ(g_kicks, 1);  // the transmitter is started once per queued frame
  EXPECT_TRUE(ra.tx_pending());
  // The TX ring holds 128 bytes: one 48-byte FD frame (54 bytes) fits twice, not three times.
  ASSERT_EQ(a.send(f), CanStatus::kOk);
  EXPECT_EQ(a.send(f), CanStatus::kBufferFull);
  EXPECT_EQ(g_kicks, 2);
  std::uint8_t byte = 0;
  while (ra.tx_pop(byte))
    ASSERT_TRUE(rb.rx_push(byte));
  EXPECT_FALSE(ra.tx_pending());
  hal::CanFrame got;
  ASSERT_EQ(b.receive(got), CanStatus::kOk);
  EXPECT_TRUE(same(got, f));
  ASSERT_EQ(b.receive(got), CanStatus::kOk);
  EXPECT_EQ(b.receive(got), CanStatus::kWouldBlock);
}

TEST(RingByteStream, FullRxRingLosesAndCountsBytes) {
  node::RingByteStream<64, 128> r;
  SerialCanPort p(r);
  for (int i = 0; i < 64; ++i)
    ASSERT_TRUE(r.rx_push(0x55));
  EXPECT_FALSE(r.rx_push(0x55));
  EXPECT_FALSE(r.rx_push(0x55));
  EXPECT_EQ(r.rx_lost(), 2u);
  hal::CanFrame got;
  EXPECT_EQ(p.receive(got), CanStatus::kWouldBlock);
  EXPECT_EQ(p.rx_stats().garbage_bytes, 64u);
}

TEST(RingByteStream, FrameCutByALostByteIsDroppedAndTheNextOneDelivered) {
  node::RingByteStream<256, 128> r;
  SerialCanPort p(r);
  std::uint8_t buf[node::kSerialMaxEncodedBytes];
  const hal::CanFrame f = make_frame(0x10, 8, false, 3);
  const std::size_t n = node::encode_serial_frame(f, buf, sizeof buf);
  for (std::size_t i = 0; i < n; ++i) {
    if (i != 5) {  // an overrun lost this byte
      ASSERT_TRUE(r.rx_push(buf[i]));
    }
  }
  for (std::size_t i = 0; i < n; ++i)
    ASSERT_TRUE(r.rx_push(buf[i]));
  hal::CanFrame got;
  ASSERT_EQ(p.receive(got), CanStatus::kOk);
  EXPECT_TRUE(same(got, f));
  EXPECT_EQ(p.rx_stats().dropped_frames(), 1u);
  EXPECT_EQ(p.rx_stats().frames, 1u);
}
