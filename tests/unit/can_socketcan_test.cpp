// The SocketCAN port through a shim of its system calls (this kernel has no CAN): every error
// path — ENOBUFS/EAGAIN with the stale frame replaced, ENETDOWN, the interface gone and back,
// error frames by class, the bus state they move (warning, passive, bus-off, restarted) — and
// the frame layouts written and read.
#include <errno.h>
#include <gtest/gtest.h>
#include <linux/can.h>
#include <linux/can/error.h>

#include <cstring>
#include <deque>
#include <vector>

#include "ffdrive/hal/socketcan.hpp"

using namespace ffdrive;
using hal::CanStatus;

namespace {

class FakeOps final : public hal::SocketCanOps {
 public:
  // Behaviour knobs.
  int open_result = 5;
  std::deque<long> write_results;  // consumed per write; empty: success
  std::deque<canfd_frame> rx;
  std::deque<std::size_t> rx_sizes;
  int read_error = EAGAIN;
  unsigned index = 7;
  bool up = true;
  // What happened.
  std::vector<canfd_frame> written;
  std::vector<std::size_t> written_sizes;
  int opens = 0, closes = 0;

  int open_bound(const char*) override {
    ++opens;
    return open_result;
  }
  long write(int, const void* buf, std::size_t len) override {
    if (!write_results.empty()) {
      const long r = write_results.front();
      write_results.pop_front();
      if (r < 0)
        return r;
    }
    canfd_frame f{};
    std::memcpy(&f, buf, len);
    written.push_back(f);
    written_sizes.push_back(len);
    return static_cast<long>(len);
  }
  long read(int, void* buf, std::size_t) override {
    if (rx.empty())
      return -read_error;
    std::memcpy(buf, &rx.front(), sizeof(canfd_frame));
    const std::size_t n = rx_sizes.front();
    rx.pop_front();
    rx_sizes.pop_front();
    return static_cast<long>(n);
  }
  void close(int) override { ++closes; }
  unsigned if_index(const char*) override { return index; }
  bool if_up(const char*) override { return up; }
};

hal::CanFrame frame(std::uint32_t id, std::uint8_t len, bool fd, std::uint8_t fill = 0) {
  hal::CanFrame f;
  f.id = id;
  f.len = len;
  f.fd = fd;
  f.data.fill(fill);
  return f;
}

}  // namespace

TEST(SocketCan, WritesClassicAndFdLayouts) {
  FakeOps ops;
  hal::SocketCanPort port("vcan0", ops);
  ASSERT_TRUE(port.open());
  EXPECT_EQ(port.send(frame(0x080, 1, false, 7)), CanStatus::kOk);
  EXPECT_EQ(port.send(frame(0x201, 64, true, 9)), CanStatus::kOk);
  ASSERT_EQ(ops.written.size(), 2u);
  EXPECT_EQ(ops.written_sizes[0], CAN_MTU);
  EXPECT_EQ(ops.written_sizes[1], CANFD_MTU);
  EXPECT_EQ(ops.written[1].flags & CANFD_BRS, CANFD_BRS);
  EXPECT_EQ(ops.written[1].len, 64);
  EXPECT_EQ(ops.written[1].data[63], 9);
  EXPECT_EQ(port.send(frame(0x080, 9, false)), CanStatus::kError);  // 9 bytes classic
  EXPECT_EQ(port.send(frame(0x800, 1, false)), CanStatus::kError);  // not an 11-bit id
  EXPECT_EQ(port.stats().sent, 2u);
}

// A full queue parks the frame; a newer frame of the same id replaces the parked one (a stale
// cyclic frame is never queued behind); order is kept across ids; service() flushes.
TEST(SocketCan, BufferFullParksAndReplacesStaleFrames) {
  FakeOps ops;
  hal::SocketCanPort port("vcan0", ops);
  ASSERT_TRUE(port.open());
  ops.write_results = {-ENOBUFS};
  EXPECT_EQ(port.send(frame(0x201, 64, true, 1)), CanStatus::kBufferFull);
  EXPECT_EQ(port.parked(), 1u);
  ops.write_results = {-ENOBUFS, -ENOBUFS};
  EXPECT_EQ(port.send(frame(0x201, 64, true, 2)), CanStatus::kBufferFull);  // replaces seq 1
  EXPECT_EQ(port.parked(), 1u);
  EXPECT_EQ(port.stats().replaced, 1u);
  ops.write_results = {-EAGAIN};
  EXPECT_EQ(port.send(frame(0x080, 1, false, 3)), CanStatus::kWouldBlock);
  EXPECT_EQ(port.parked(), 2u);
  EXPECT_TRUE(ops.written.empty());
  EXPECT_EQ(port.service(), CanStatus::kOk);  // the queue drained: both go, oldest first
  ASSERT_EQ(ops.written.size(), 2u);
  EXPECT_EQ(ops.written[0].can_id, 0x201u);
  EXPECT_EQ(ops.written[0].data[0], 2);  // the newer command, not the stale one
  EXPECT_EQ(ops.written[1].can_id, 0x080u);
  EXPECT_EQ(port.parked(), 0u);
  EXPECT_EQ(port.stats().buffer_full, 2u);
  EXPECT_EQ(port.stats().would_block, 1u);
}

TEST(SocketCan, ParkTableFullDropsTheOldest) {
  FakeOps ops;
  hal::SocketCanPort port("vcan0", ops);
  ASSERT_TRUE(port.open());
  for (std::uint32_t i = 0; i < hal::SocketCanPort::kParkSlots + 2; ++i) {
    ops.write_results = {-ENOBUFS, -ENOBUFS};
    port.send(frame(0x100 + i, 8, false));
  }
  EXPECT_EQ(port.parked(), hal::SocketCanPort::kParkSlots);
  EXPECT_EQ(port.stats().dropped, 2u);
  ops.write_results.clear();  // the kernel queue has room again
  EXPECT_EQ(port.service(), CanStatus::kOk);
  ASSERT_EQ(ops.written.size(), hal::SocketCanPort::kParkSlots);
  EXPECT_EQ(ops.written.front().can_id, 0x102u);  // 0x100 and 0x101 were dropped
}

TEST(SocketCan, NetworkDownIsReportedAndClearsWhenUp) {
  FakeOps ops;
  hal::SocketCanPort port("vcan0", ops);
  ASSERT_TRUE(port.open());
  ops.write_results = {-ENETDOWN};
  EXPECT_EQ(port.send(frame(0x080, 1, false)), CanStatus::kNetworkDown);
  EXPECT_EQ(port.status(), CanStatus::kNetworkDown);
  EXPECT_TRUE(port.is_open());  // the binding survives a link down
  ops.up = false;
  EXPECT_EQ(port.service(), CanStatus::kNetworkDown);
  ops.up = true;
  EXPECT_EQ(port.service(), CanStatus::kOk);
  EXPECT_EQ(port.send(frame(0x080, 1, false)), CanStatus::kOk);
  EXPECT_EQ(port.stats().network_down, 1u);
}

// The interface disappears (ENODEV, or its index changes): the port closes, reports kGone and
// reopens once the interface is back and up.
TEST(SocketCan, InterfaceGoneAndBack) {
  FakeOps ops;
  hal::SocketCanPort port("vcan0", ops);
  ASSERT_TRUE(port.open());
  ops.write_results = {-ENODEV};
  EXPECT_EQ(port.send(frame(0x080, 1, false)), CanStatus::kGone);
  EXPECT_FALSE(port.is_open());
  EXPECT_EQ(ops.closes, 1);
  EXPECT_EQ(port.send(frame(0x080, 1, false)), CanStatus::kGone);
  hal::CanFrame f;
  EXPECT_EQ(port.receive(f), CanStatus::kGone);
  ops.index = 0;  // still gone
  EXPECT_EQ(port.service(), CanStatus::kGone);
  EXPECT_EQ(ops.opens, 1);
  ops.index = 9;  // re-created
  EXPECT_EQ(port.service(), CanStatus::kOk);
  EXPECT_TRUE(port.is_open());
  EXPECT_EQ(ops.opens, 2);
  EXPECT_EQ(port.stats().reopens, 1u);
  // Deleted and re-created behind our back: the old binding is dead.
  ops.index = 11;
  EXPECT_EQ(port.service(), CanStatus::kOk);  // noticed, closed, reopened on the new index
  EXPECT_EQ(ops.closes, 2);
  EXPECT_EQ(ops.opens, 3);
  // A read that finds the device gone.
  ops.read_error = ENODEV;
  EXPECT_EQ(port.receive(f), CanStatus::kGone);
  EXPECT_FALSE(port.is_open());
  // Opening fails while the interface is missing.
  ops.open_result = -ENODEV;
  EXPECT_FALSE(port.open());
  EXPECT_EQ(port.status(), CanStatus::kGone);
  EXPECT_EQ(port.last_errno(), ENODEV);
}

TEST(SocketCan, ReceivesFramesAndCountsErrorFrames) {
  FakeOps ops;
  hal::SocketCanPort port("vcan0", ops);
  ASSERT_TRUE(port.open());
  canfd_frame in{};
  in.can_id = 0x181;
  in.len = 32;
  in.data[31] = 0xAB;
  ops.rx.push_back(in);
  ops.rx_sizes.push_back(CANFD_MTU);
  canfd_frame classic{};
  classic.can_id = 0x610;
  classic.len = 8;
  ops.rx.push_back(classic);
  ops.rx_sizes.push_back(CAN_MTU);
  canfd_frame err{};
  err.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF;
  err.len = 8;
  ops.rx.push_back(err);
  ops.rx_sizes.push_back(CAN_MTU);
  canfd_frame ext{};
  ext.can_id = CAN_EFF_FLAG | 0x181;
  ext.len = 0;
  ops.rx.push_back(ext);
  ops.rx_sizes.push_back(CAN_MTU);

  hal::CanFrame f;
  ASSERT_EQ(port.receive(f), CanStatus::kOk);
  EXPECT_TRUE(f.fd);
  EXPECT_EQ(f.id, 0x181u);
  EXPECT_EQ(f.len, 32);
  EXPECT_EQ(f.data[31], 0xAB);
  ASSERT_EQ(port.receive(f), CanStatus::kOk);
  EXPECT_FALSE(f.fd);
  EXPECT_EQ(f.id, 0x610u);
  EXPECT_EQ(port.receive(f), CanStatus::kError);
  EXPECT_EQ(port.last_error_class(), static_cast<std::uint32_t>(CAN_ERR_BUSOFF));
  EXPECT_EQ(port.stats().error_frames, 1u);
  EXPECT_EQ(port.stats().bus_off, 1u);
  ASSERT_EQ(port.receive(f), CanStatus::kOk);
  EXPECT_NE(f.id, 0x181u);  // an extended id keeps its flag: it can never match ours
  EXPECT_EQ(port.receive(f), CanStatus::kWouldBlock);
}

namespace {

// Queues one error frame as the kernel delivers it (classic layout, 8 data bytes).
void push_error(FakeOps& ops, std::uint32_t cls, std::uint8_t crtl = 0) {
  canfd_frame e{};
  e.can_id = CAN_ERR_FLAG | cls;
  e.len = CAN_ERR_DLC;
  e.data[1] = crtl;
  ops.rx.push_back(e);
  ops.rx_sizes.push_back(CAN_MTU);
}

CanStatus read_one(hal::SocketCanPort& port) {
  hal::CanFrame f;
  return port.receive(f);
}

}  // namespace

// Each state the kernel reports, in the order a failing bus goes through them and back.
TEST(SocketCan, ErrorFramesMoveTheBusState) {
  FakeOps ops;
  hal::SocketCanPort port("vcan0", ops);
  ASSERT_TRUE(port.open());
  EXPECT_EQ(port.bus_state(), hal::CanBusState::kErrorActive);
  struct Step {
    std::uint32_t cls;
    std::uint8_t crtl;
    hal::CanBusState after;
  };
  const Step steps[] = {
      {CAN_ERR_CRTL, CAN_ERR_CRTL_RX_WARNING, hal::CanBusState::kErrorWarning},
      {CAN_ERR_CRTL, CAN_ERR_CRTL_TX_WARNING, hal::CanBusState::kErrorWarning},  // no change
      {CAN_ERR_CRTL, CAN_ERR_CRTL_TX_PASSIVE, hal::CanBusState::kErrorPassive},
      {CAN_ERR_CRTL, CAN_ERR_CRTL_RX_OVERFLOW, hal::CanBusState::kErrorPassive},  // kept
      {CAN_ERR_BUSOFF, 0, hal::CanBusState::kBusOff},
      {CAN_ERR_RESTARTED, 0, hal::CanBusState::kErrorActive},
      {CAN_ERR_CRTL, CAN_ERR_CRTL_RX_PASSIVE, hal::CanBusState::kErrorPassive},
      {CAN_ERR_CRTL, CAN_ERR_CRTL_ACTIVE, hal::CanBusState::kErrorActive},
  };
  for (const Step& s : steps) {
    push_error(ops, s.cls, s.crtl);
    EXPECT_EQ(read_one(port), CanStatus::kError);
    EXPECT_EQ(port.bus_state(), s.after)
        << "class 0x" << std::hex << s.cls << " crtl 0x" << static_cast<int>(s.crtl);
  }
  const hal::SocketCanStats& st = port.stats();
  EXPECT_EQ(st.error_frames, 8u);
  EXPECT_EQ(st.err_controller, 6u);
  EXPECT_EQ(st.bus_off, 1u);
  EXPECT_EQ(st.err_restarted, 1u);
  EXPECT_EQ(st.state_changes, 6u);  // warning, passive, bus-off, active, passive, active
  EXPECT_EQ(st.to_error_warning, 1u);
  EXPECT_EQ(st.to_error_passive, 2u);
  EXPECT_EQ(st.to_bus_off, 1u);
  EXPECT_EQ(st.to_error_active, 2u);
  EXPECT_EQ(st.received, 0u);  // none of them reached the protocol
}

// Protocol violation, ACK, lost arbitration, transceiver, TX timeout, bus error: counted by
// class, the state kept; a frame with several classes counts in each, the worst state wins.
TEST(SocketCan, OtherErrorClassesAreCountedWithoutAStateChange) {
  FakeOps ops;
  hal::SocketCanPort port("vcan0", ops);
  ASSERT_TRUE(port.open());
  push_error(ops, CAN_ERR_PROT);
  push_error(ops, CAN_ERR_PROT);
  push_error(ops, CAN_ERR_ACK);
  push_error(ops, CAN_ERR_LOSTARB);
  push_error(ops, CAN_ERR_TRX);
  push_error(ops, CAN_ERR_TX_TIMEOUT);
  push_error(ops, CAN_ERR_BUSERROR);
  push_error(ops, CAN_ERR_CNT);  // a class this port does not name
  for (int i = 0; i < 8; ++i)
    EXPECT_EQ(read_one(port), CanStatus::kError);
  const hal::SocketCanStats& st = port.stats();
  EXPECT_EQ(port.bus_state(), hal::CanBusState::kErrorActive);
  EXPECT_EQ(st.state_changes, 0u);
  EXPECT_EQ(st.error_frames, 8u);
  EXPECT_EQ(st.err_protocol, 2u);
  EXPECT_EQ(st.err_ack, 1u);
  EXPECT_EQ(st.err_lost_arbitration, 1u);
  EXPECT_EQ(st.err_transceiver, 1u);
  EXPECT_EQ(st.err_tx_timeout, 1u);
  EXPECT_EQ(st.err_bus_error, 1u);
  EXPECT_EQ(st.err_other, 1u);
  EXPECT_EQ(st.err_controller, 0u);
  EXPECT_EQ(port.last_error_class(), static_cast<std::uint32_t>(CAN_ERR_CNT));

  push_error(ops, CAN_ERR_PROT | CAN_ERR_CRTL | CAN_ERR_BUSOFF, CAN_ERR_CRTL_TX_PASSIVE);
  EXPECT_EQ(read_one(port), CanStatus::kError);
  EXPECT_EQ(port.bus_state(), hal::CanBusState::kBusOff);
  EXPECT_EQ(st.err_protocol, 3u);
  EXPECT_EQ(st.err_controller, 1u);
  EXPECT_EQ(st.bus_off, 1u);
  EXPECT_EQ(st.state_changes, 1u);
}

// A data frame queued behind an error frame is still read; a reopen starts error-active.
TEST(SocketCan, ReadsPastErrorFramesAndReopensErrorActive) {
  FakeOps ops;
  hal::SocketCanPort port("vcan0", ops);
  ASSERT_TRUE(port.open());
  push_error(ops, CAN_ERR_BUSOFF);
  canfd_frame fb{};
  fb.can_id = 0x181;
  fb.len = 32;
  ops.rx.push_back(fb);
  ops.rx_sizes.push_back(CANFD_MTU);
  EXPECT_EQ(read_one(port), CanStatus::kError);
  hal::CanFrame f;
  ASSERT_EQ(port.receive(f), CanStatus::kOk);
  EXPECT_EQ(f.id, 0x181u);
  EXPECT_EQ(port.bus_state(), hal::CanBusState::kBusOff);
  ops.read_error = ENODEV;
  EXPECT_EQ(read_one(port), CanStatus::kGone);
  EXPECT_EQ(port.bus_state(), hal::CanBusState::kBusOff);  // closed: nothing new learnt
  ops.read_error = EAGAIN;
  ops.index = 12;
  EXPECT_EQ(port.service(), CanStatus::kOk);
  EXPECT_EQ(port.stats().reopens, 1u);
  EXPECT_EQ(port.bus_state(), hal::CanBusState::kErrorActive);
  EXPECT_EQ(port.stats().to_error_active, 0u);  // a reset, not a reported recovery
}

TEST(SocketCan, RealSocketFailsCleanlyWithoutCan) {
  // On a kernel without CAN (these machines) or without the interface, open() refuses with a
  // reason instead of crashing; where vcan exists this still passes (no such interface).
  hal::SocketCanPort port("nosuchcan9");
  EXPECT_FALSE(port.open());
  EXPECT_NE(port.last_errno(), 0);
  EXPECT_EQ(port.status(), CanStatus::kGone);
}
