// The candump log decoder: candump's line formats, and frames described by name and field.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "ffdrive/can/codec.hpp"
#include "ffdrive/sim/can_decode.hpp"

using namespace ffdrive;

TEST(CanDecode, ParsesCandumpLines) {
  double t = 0.0;
  std::string ifname;
  can::Frame f;
  ASSERT_TRUE(sim::parse_candump_line("(1700000000.000123) vcan0 080#05", t, ifname, f));
  EXPECT_DOUBLE_EQ(t, 1700000000.000123);
  EXPECT_EQ(ifname, "vcan0");
  EXPECT_EQ(f.id, 0x080u);
  EXPECT_FALSE(f.fd);
  EXPECT_EQ(f.len, 1);
  EXPECT_EQ(f.data[0], 5);
  // CAN FD: "##" then one flags nibble (1 = bit-rate switch), then the data.
  ASSERT_TRUE(sim::parse_candump_line("(1.5) can1 190##1" + std::string(40, '0'), t, ifname, f));
  EXPECT_TRUE(f.fd);
  EXPECT_EQ(f.len, 20);
  EXPECT_EQ(ifname, "can1");
  ASSERT_TRUE(sim::parse_candump_line("(2.0) vcan0 123#R", t, ifname, f));
  EXPECT_NE(f.id, 0x123u);  // remote frame: flagged, never one of ours
  ASSERT_TRUE(sim::parse_candump_line("(2.0) vcan0 12345678#00", t, ifname, f));
  EXPECT_NE(f.id & 0x80000000u, 0u);  // 29-bit id
  ASSERT_TRUE(sim::parse_candump_line("(2.0) vcan0 000#\r\n", t, ifname, f));
  EXPECT_EQ(f.len, 0);
  for (const char* bad : {"", "vcan0 080#05", "(x) vcan0 080#05", "(1.0) vcan0 080#0",
                          "(1.0) vcan0 080#zz", "(1.0) vcan0 #05", "(1.0) vcan0"}) {
    EXPECT_FALSE(sim::parse_candump_line(bad, t, ifname, f)) << bad;
  }
}

TEST(CanDecode, DescribesFramesByNameAndField) {
  can::Frame f;
  ASSERT_EQ(can::encode(can::Sync{7}, f), can::Reject::kNone);
  EXPECT_EQ(sim::describe_frame(f), "SYNC counter=7");
  can::DriveCommand c;
  c.sync_counter = 7;
  c.controlword = can::kCwEnableOperation;
  c.target_torque_uNm[1] = -71855;
  c.torque_offset_uNm[1] = -315279;
  ASSERT_EQ(can::encode(c, f), can::Reject::kNone);
  const std::string d = sim::describe_frame(f);
  EXPECT_NE(d.find("drive command"), std::string::npos) << d;
  EXPECT_NE(d.find("controlword=0x000F"), std::string::npos) << d;
  EXPECT_NE(d.find("target_mNm=0.000,-71.855,"), std::string::npos) << d;
  EXPECT_NE(d.find("offset_mNm=0.000,-315.279,"), std::string::npos) << d;
  ASSERT_EQ(can::encode(can::Command{can::CommandCode::kEnable, 3, 0}, f), can::Reject::kNone);
  EXPECT_EQ(sim::describe_frame(f), "command enable token=3 argument=0");
  f.len = 7;
  EXPECT_EQ(sim::describe_frame(f), "REFUSED (wrong length) id 0x610 len 7 classic");
  can::Emcy e{can::kEmcyCommunication, 0x11, 2, 0x610, 1};
  ASSERT_EQ(can::encode(can::kFirmwareNode, e, f), can::Reject::kNone);
  EXPECT_NE(sim::describe_frame(f).find("EMCY node=0x10 code=0x8100"), std::string::npos);
  f = can::Frame{};
  f.id = 0x123;
  EXPECT_EQ(sim::describe_frame(f), "REFUSED (unknown id) id 0x123 len 0 classic");
}

TEST(CanDecode, DecodesAFileAndRefusesGarbage) {
  const std::string path = ::testing::TempDir() + "/can_decode_test.log";
  std::FILE* w = std::fopen(path.c_str(), "w");
  ASSERT_NE(w, nullptr);
  std::fputs("(1.000001) vcan0 080#01\n(1.000002) vcan0 701#05\n", w);
  std::fclose(w);
  char buf[4096] = {};
  std::FILE* out = fmemopen(buf, sizeof buf, "w");
  std::string err;
  ASSERT_TRUE(sim::decode_candump_file(path, out, err)) << err;
  std::fclose(out);
  EXPECT_NE(std::string(buf).find("1.000001 vcan0 0x080 SYNC counter=1"), std::string::npos) << buf;
  EXPECT_NE(std::string(buf).find("heartbeat node=0x01 state=0x05"), std::string::npos) << buf;
  w = std::fopen(path.c_str(), "w");
  std::fputs("(1.0) vcan0 080#01\nnot a frame\n", w);
  std::fclose(w);
  std::FILE* sink = std::fopen("/dev/null", "w");
  EXPECT_FALSE(sim::decode_candump_file(path, sink, err));
  EXPECT_NE(err.find(":2:"), std::string::npos) << err;
  EXPECT_FALSE(sim::decode_candump_file(path + ".missing", sink, err));
  std::fclose(sink);
}

// candump -l writes an error frame with its 8-digit id (CAN_ERR_FLAG set): named by class and
// controller state, never taken for a protocol frame.
TEST(CanDecode, DescribesErrorFrames) {
  double t = 0.0;
  std::string ifname;
  can::Frame f;
  ASSERT_TRUE(sim::parse_candump_line("(1.5) vcan0 20000004#0004000000000000", t, ifname, f));
  EXPECT_EQ(sim::describe_frame(f),
            "CAN error frame class=0x004 controller crtl=rx-warning data=0004000000000000");
  ASSERT_TRUE(sim::parse_candump_line("(1.6) vcan0 20000004#0020000000000000", t, ifname, f));
  EXPECT_NE(sim::describe_frame(f).find("crtl=tx-passive"), std::string::npos);
  ASSERT_TRUE(sim::parse_candump_line("(1.7) vcan0 20000040#0000000000000000", t, ifname, f));
  EXPECT_EQ(sim::describe_frame(f), "CAN error frame class=0x040 bus-off data=0000000000000000");
  ASSERT_TRUE(sim::parse_candump_line("(1.8) vcan0 20000108#0000000000000000", t, ifname, f));
  EXPECT_EQ(sim::describe_frame(f),
            "CAN error frame class=0x108 protocol restarted data=0000000000000000");
  // An extended data frame (no error flag) stays refused as an unknown id.
  ASSERT_TRUE(sim::parse_candump_line("(1.9) vcan0 12345678#00", t, ifname, f));
  EXPECT_NE(sim::describe_frame(f).find("REFUSED (unknown id)"), std::string::npos);
}
