// The UART bridge's stream side (sim/uart_bridge.hpp): this machine has no vcan, so the CAN side
// is the in-memory bus and the serial side a socket pair standing in for QEMU's chardev (and a
// Unix and a TCP listener for the endpoint opener). Frames both ways, in order and intact; the
// stream's noise and bad frames counted and kept off the bus; the bridge's own frames not
// echoed back; a stalled board's queue bounded; the end of the stream reported.
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "ffdrive/hal/memory_bus.hpp"
#include "ffdrive/node/serial_frame.hpp"
#include "ffdrive/sim/uart_bridge.hpp"

using namespace ffdrive;
using sim::SerialEndpoint;
using sim::UartBridge;

namespace {

hal::CanFrame make_frame(std::uint32_t id, std::uint8_t len, bool fd, std::uint8_t fill) {
  hal::CanFrame f;
  f.id = id;
  f.len = len;
  f.fd = fd;
  for (std::size_t i = 0; i < len; ++i)
    f.data[i] = static_cast<std::uint8_t>(fill * 7 + i);
  return f;
}

bool same(const hal::CanFrame& a, const hal::CanFrame& b) {
  return a.id == b.id && a.len == b.len && a.fd == b.fd && a.data == b.data;
}

std::vector<std::uint8_t> encode(const hal::CanFrame& f) {
  std::vector<std::uint8_t> out(node::kSerialMaxEncodedBytes);
  out.resize(node::encode_serial_frame(f, out.data(), out.size()));
  return out;
}

// QEMU's side of the socket pair: writes bytes, decodes what the bridge sends.
struct Board {
  int fd;
  node::SerialFrameDecoder decoder;
  void write_all(const std::vector<std::uint8_t>& b) {
    std::size_t done = 0;
    while (done < b.size()) {
      const ssize_t n = ::write(fd, b.data() + done, b.size() - done);
      ASSERT_GT(n, 0);
      done += static_cast<std::size_t>(n);
    }
  }
  std::vector<hal::CanFrame> read_frames() {
    std::vector<hal::CanFrame> got;
    std::uint8_t buf[4096];
    for (;;) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 0) <= 0)
        break;
      const ssize_t n = ::read(fd, buf, sizeof buf);
      if (n <= 0)
        break;
      hal::CanFrame f;
      for (ssize_t i = 0; i < n; ++i) {
        if (decoder.feed(buf[i], f))
          got.push_back(f);
      }
    }
    return got;
  }
};

class UartBridgeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    int sv[2];
    ASSERT_EQ(::socketpair(AF_UNIX, SOCK_STREAM | SOCK_NONBLOCK, 0, sv), 0);
    bridge_fd = sv[0];
    board.fd = sv[1];
    bridge_port = bus.open();
    peer = bus.open();
  }
  void TearDown() override {
    ::close(bridge_fd);
    if (board.fd >= 0)
      ::close(board.fd);
  }
  std::vector<hal::CanFrame> bus_frames() {
    std::vector<hal::CanFrame> got;
    hal::CanFrame f;
    while (peer->receive(f) == hal::CanStatus::kOk)
      got.push_back(f);
    return got;
  }

  int bridge_fd = -1;
  Board board{-1, {}};
  hal::MemoryBus bus;
  hal::MemoryBus::Port* bridge_port = nullptr;
  hal::MemoryBus::Port* peer = nullptr;  // another node on the bus
};

}  // namespace

TEST_F(UartBridgeTest, FramesFromTheStreamGoOnTheBus) {
  UartBridge bridge(bridge_fd, *bridge_port);
  std::vector<hal::CanFrame> sent;
  std::vector<std::uint8_t> bytes;
  for (std::uint8_t len = 0; len <= 8; ++len)
    sent.push_back(make_frame(0x100u + len, len, false, len));
  for (int n : {12, 16, 20, 24, 32, 48, 64})
    sent.push_back(make_frame(0x600u + static_cast<std::uint32_t>(n), static_cast<std::uint8_t>(n),
                              true, static_cast<std::uint8_t>(n)));
  for (const hal::CanFrame& f : sent) {
    const std::vector<std::uint8_t> e = encode(f);
    bytes.insert(bytes.end(), e.begin(), e.end());
  }
  board.write_all(bytes);
  for (int i = 0; i < 5; ++i)
    ASSERT_TRUE(bridge.step(10));
  const std::vector<hal::CanFrame> got = bus_frames();
  ASSERT_EQ(got.size(), sent.size());
  for (std::size_t i = 0; i < sent.size(); ++i)
    EXPECT_TRUE(same(got[i], sent[i])) << i;
  EXPECT_EQ(bridge.stats().frames_to_can, sent.size());
  EXPECT_EQ(bridge.stats().stream_bytes_in, bytes.size());
  EXPECT_EQ(bridge.decode_stats().dropped_frames(), 0u);
}

TEST_F(UartBridgeTest, FramesFromTheBusGoIntoTheStreamAndNoEchoComesBack) {
  UartBridge bridge(bridge_fd, *bridge_port);
  std::vector<hal::CanFrame> sent;
  for (int k = 0; k < 200; ++k) {
    const bool fd = (k % 3) == 0;
    sent.push_back(make_frame(static_cast<std::uint32_t>(k * 7) & 0x7FFu,
                              fd ? std::uint8_t{64} : static_cast<std::uint8_t>(k % 9), fd,
                              static_cast<std::uint8_t>(k)));
    ASSERT_EQ(peer->send(sent.back()), hal::CanStatus::kOk);
  }
  for (int i = 0; i < 5; ++i)
    ASSERT_TRUE(bridge.step(10));
  const std::vector<hal::CanFrame> got = board.read_frames();
  ASSERT_EQ(got.size(), sent.size());
  for (std::size_t i = 0; i < sent.size(); ++i)
    EXPECT_TRUE(same(got[i], sent[i])) << i;
  EXPECT_EQ(bridge.stats().frames_to_stream, sent.size());
  EXPECT_EQ(board.decoder.stats().dropped_frames(), 0u);

  // A frame from the board goes on the bus once; the bridge does not hear itself.
  board.write_all(encode(make_frame(0x181, 8, false, 1)));
  for (int i = 0; i < 3; ++i)
    ASSERT_TRUE(bridge.step(10));
  EXPECT_EQ(bus_frames().size(), 1u);
  EXPECT_TRUE(board.read_frames().empty());
  EXPECT_EQ(bridge.stats().frames_to_stream, sent.size());
}

TEST_F(UartBridgeTest, NoiseAndBadFramesAreCountedAndKeptOffTheBus) {
  UartBridge bridge(bridge_fd, *bridge_port);
  std::vector<std::uint8_t> bytes{0x11, 0x22, 0x33};  // noise before any marker
  std::vector<std::uint8_t> good = encode(make_frame(0x300, 8, false, 2));
  std::vector<std::uint8_t> bad = good;
  bad[7] = static_cast<std::uint8_t>(bad[7] ^ 0x10);  // a payload bit flipped: CRC
  bytes.insert(bytes.end(), bad.begin(), bad.end());
  bytes.insert(bytes.end(), good.begin(), good.begin() + 5);  // cut short
  bytes.insert(bytes.end(), good.begin(), good.end());
  board.write_all(bytes);
  for (int i = 0; i < 3; ++i)
    ASSERT_TRUE(bridge.step(10));
  const std::vector<hal::CanFrame> got = bus_frames();
  ASSERT_EQ(got.size(), 1u);
  EXPECT_TRUE(same(got[0], make_frame(0x300, 8, false, 2)));
  EXPECT_EQ(bridge.decode_stats().garbage_bytes, 3u);
  EXPECT_EQ(bridge.decode_stats().bad_check, 1u);
  EXPECT_EQ(bridge.decode_stats().truncated, 1u);
  const std::string c = bridge.counters();
  EXPECT_NE(c.find("drop_bad_check=1\n"), std::string::npos) << c;
  EXPECT_NE(c.find("drop_truncated=1\n"), std::string::npos) << c;
  EXPECT_NE(c.find("frames_stream_to_can=1\n"), std::string::npos) << c;
}

TEST_F(UartBridgeTest, AStalledBoardGetsABoundedQueue) {
  const int small = 4096;  // a small socket buffer: the bridge's own queue fills soon
  ASSERT_EQ(::setsockopt(bridge_fd, SOL_SOCKET, SO_SNDBUF, &small, sizeof small), 0);
  UartBridge bridge(bridge_fd, *bridge_port);
  // The board reads nothing: the socket buffer fills, then the bridge's queue, then frames are
  // dropped and counted. The bus queue holds 256 frames: send in rounds.
  std::uint64_t offered = 0;
  for (int round = 0; round < 100 && bridge.stats().to_stream_dropped == 0; ++round) {
    for (int k = 0; k < 250; ++k) {
      ASSERT_EQ(peer->send(make_frame(0x200, 64, true, static_cast<std::uint8_t>(k))),
                hal::CanStatus::kOk);
      ++offered;
    }
    ASSERT_TRUE(bridge.step(0));
  }
  EXPECT_GT(bridge.stats().to_stream_dropped, 0u);
  EXPECT_LE(bridge.stream_queued(), UartBridge::kStreamQueueBytes);
  EXPECT_EQ(bridge.stats().frames_to_stream + bridge.stats().to_stream_dropped, offered);
}

TEST_F(UartBridgeTest, TheEndOfTheStreamIsReported) {
  UartBridge bridge(bridge_fd, *bridge_port);
  ASSERT_TRUE(bridge.step(0));
  ::close(board.fd);
  board.fd = -1;
  EXPECT_FALSE(bridge.step(10));
  EXPECT_EQ(bridge.end(), UartBridge::End::kClosed);
  EXPECT_FALSE(bridge.step(0));  // stays ended
}

TEST(SerialEndpoint, ParsesTheThreeForms) {
  SerialEndpoint ep;
  std::string err;
  ASSERT_TRUE(sim::parse_serial_endpoint("unix:/tmp/qemu-uart0.sock", ep, err)) << err;
  EXPECT_EQ(ep.kind, SerialEndpoint::Kind::kUnix);
  EXPECT_EQ(ep.path, "/tmp/qemu-uart0.sock");
  ASSERT_TRUE(sim::parse_serial_endpoint("tcp:localhost:4555", ep, err)) << err;
  EXPECT_EQ(ep.kind, SerialEndpoint::Kind::kTcp);
  EXPECT_EQ(ep.host, "localhost");
  EXPECT_EQ(ep.port, 4555u);
  ASSERT_TRUE(sim::parse_serial_endpoint("/dev/pts/7", ep, err)) << err;
  EXPECT_EQ(ep.kind, SerialEndpoint::Kind::kPath);
  for (const char* bad : {"", "unix:", "tcp:", "tcp:host", "tcp::45", "tcp:host:", "tcp:host:0",
                          "tcp:host:65536", "tcp:host:12a", "tcp:host:99999999999"}) {
    err.clear();
    EXPECT_FALSE(sim::parse_serial_endpoint(bad, ep, err)) << bad;
    EXPECT_FALSE(err.empty()) << bad;
  }
  EXPECT_FALSE(sim::parse_serial_endpoint("unix:" + std::string(200, 'x'), ep, err));
}

TEST(SerialEndpoint, OpensUnixAndTcpListenersAndExplainsAFailure) {
  // A Unix listener, as QEMU's -serial unix:PATH,server=on.
  char dir[] = "/tmp/uart_bridge_testXXXXXX";
  ASSERT_NE(::mkdtemp(dir), nullptr);
  const std::string path = std::string(dir) + "/s";
  const int ls = ::socket(AF_UNIX, SOCK_STREAM, 0);
  sockaddr_un ua{};
  ua.sun_family = AF_UNIX;
  std::snprintf(ua.sun_path, sizeof ua.sun_path, "%s", path.c_str());
  ASSERT_EQ(::bind(ls, reinterpret_cast<sockaddr*>(&ua), sizeof ua), 0);
  ASSERT_EQ(::listen(ls, 1), 0);
  SerialEndpoint ep;
  std::string err;
  ASSERT_TRUE(sim::parse_serial_endpoint("unix:" + path, ep, err));
  const int fd = sim::open_serial_endpoint(ep, err);
  EXPECT_GE(fd, 0) << err;
  ::close(fd);
  ::close(ls);
  ::unlink(path.c_str());
  // Nobody listening any more: a clear message naming the endpoint.
  err.clear();
  EXPECT_LT(sim::open_serial_endpoint(ep, err), 0);
  EXPECT_NE(err.find(path), std::string::npos) << err;
  ::rmdir(dir);

  // A TCP listener on an ephemeral loopback port.
  const int ts = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in ta{};
  ta.sin_family = AF_INET;
  ta.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(ts, reinterpret_cast<sockaddr*>(&ta), sizeof ta), 0);
  socklen_t len = sizeof ta;
  ASSERT_EQ(::getsockname(ts, reinterpret_cast<sockaddr*>(&ta), &len), 0);
  ASSERT_EQ(::listen(ts, 1), 0);
  ASSERT_TRUE(
      sim::parse_serial_endpoint("tcp:127.0.0.1:" + std::to_string(ntohs(ta.sin_port)), ep, err));
  const int tfd = sim::open_serial_endpoint(ep, err);
  EXPECT_GE(tfd, 0) << err;
  ::close(tfd);
  ::close(ts);

  // A path that does not exist.
  ASSERT_TRUE(sim::parse_serial_endpoint("/nonexistent/pty", ep, err));
  EXPECT_LT(sim::open_serial_endpoint(ep, err), 0);
  EXPECT_NE(err.find("/nonexistent/pty"), std::string::npos) << err;
}
