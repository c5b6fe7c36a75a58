// The CAN frame codec (core): round trips, every refusal rule, scaled torques against NaN/Inf/
// huge/denormal inputs, random and mutated frames into every decoder, sequence counters, and
// the bus-load function against hand-counted frames.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <string>

#include "ffdrive/can/budget.hpp"
#include "ffdrive/can/bus_load.hpp"
#include "ffdrive/can/codec.hpp"
#include "ffdrive/control/state_machine.hpp"

using namespace ffdrive;
using namespace ffdrive::can;

namespace {

DriveCommand sample_command() {
  DriveCommand c;
  c.seq = 0xBEEF;
  c.sync_counter = 17;
  c.controlword = kCwEnableOperation;
  c.target_torque_uNm = {1, -2, 300000, -kMaxTorque_uNm, kMaxTorque_uNm, 0};
  c.torque_offset_uNm = {-7, 8, -9, 10, 123456, -654321};
  return c;
}

DriveFeedback sample_feedback() {
  DriveFeedback f;
  f.seq = 65535;
  f.sync_counter = 240;
  f.statusword = 0x1237;
  f.saturated_mask = 0x2A;
  f.position_counts = {0u, 1u, 0x7FFFFFFFu, 0x80000000u, 0xFFFFFFFFu, 123456789u};
  return f;
}

}  // namespace

TEST(CanCodec, RoundTripsEveryMessage) {
  Frame f;
  {
    const DriveCommand c = sample_command();
    ASSERT_EQ(encode(c, f), Reject::kNone);
    EXPECT_EQ(f.id, 0x201u);
    EXPECT_EQ(f.len, 64);
    EXPECT_TRUE(f.fd);
    // Little-endian on the wire: seq 0xBEEF -> EF BE; target[2] = 300000 = 0x000493E0.
    EXPECT_EQ(f.data[0], 0xEF);
    EXPECT_EQ(f.data[1], 0xBE);
    EXPECT_EQ(f.data[16], 0xE0);
    EXPECT_EQ(f.data[17], 0x93);
    EXPECT_EQ(f.data[18], 0x04);
    EXPECT_EQ(f.data[19], 0x00);
    DriveCommand d;
    ASSERT_EQ(decode(f, d), Reject::kNone);
    EXPECT_EQ(d.seq, c.seq);
    EXPECT_EQ(d.sync_counter, c.sync_counter);
    EXPECT_EQ(d.controlword, c.controlword);
    EXPECT_EQ(d.target_torque_uNm, c.target_torque_uNm);
    EXPECT_EQ(d.torque_offset_uNm, c.torque_offset_uNm);
  }
  {
    const DriveFeedback c = sample_feedback();
    ASSERT_EQ(encode(c, f), Reject::kNone);
    EXPECT_EQ(f.id, 0x181u);
    EXPECT_EQ(f.len, 32);
    DriveFeedback d;
    ASSERT_EQ(decode(f, d), Reject::kNone);
    EXPECT_EQ(d.seq, c.seq);
    EXPECT_EQ(d.sync_counter, 240);
    EXPECT_EQ(d.statusword, c.statusword);
    EXPECT_EQ(d.saturated_mask, c.saturated_mask);
    EXPECT_EQ(d.position_counts, c.position_counts);
  }
  {
    DriveTorque c;
    c.seq = 65535;
    c.sync_counter = 1;
    c.torque_actual_uNm = {0, 1, -1, kMaxTorque_uNm, -kMaxTorque_uNm, 1234567};
    ASSERT_EQ(encode(c, f), Reject::kNone);
    EXPECT_EQ(f.id, 0x281u);
    EXPECT_EQ(f.len, 32);
    EXPECT_TRUE(f.fd);
    DriveTorque d;
    ASSERT_EQ(decode(f, d), Reject::kNone);
    EXPECT_EQ(d.seq, c.seq);
    EXPECT_EQ(d.sync_counter, 1);
    EXPECT_EQ(d.torque_actual_uNm, c.torque_actual_uNm);
  }
  {
    Sync d;
    ASSERT_EQ(encode(Sync{240}, f), Reject::kNone);
    EXPECT_EQ(f.id, 0x080u);
    EXPECT_FALSE(f.fd);
    ASSERT_EQ(decode(f, d), Reject::kNone);
    EXPECT_EQ(d.counter, 240);
  }
  {
    FwStatus s;
    s.seq = 3;
    s.state = 5;
    s.method = 2;
    s.statusword = 0x0208;
    s.last_refusal = 6;
    s.saturated_mask = 0x3F;
    s.faults = 0x1FF;
    s.tick = 0xFFFFFFFFu;
    s.bad_frames = 65535;
    s.deadline_misses = 83;
    ASSERT_EQ(encode(s, f), Reject::kNone);
    EXPECT_EQ(f.id, 0x190u);
    FwStatus d;
    ASSERT_EQ(decode(f, d), Reject::kNone);
    EXPECT_EQ(d.tick, s.tick);
    EXPECT_EQ(d.faults, s.faults);
    EXPECT_EQ(d.deadline_misses, 83);
  }
  {
    Command c{CommandCode::kSetMethod, 42, 2};
    ASSERT_EQ(encode(c, f), Reject::kNone);
    EXPECT_EQ(f.id, 0x610u);
    EXPECT_EQ(f.len, 8);
    Command d;
    ASSERT_EQ(decode(f, d), Reject::kNone);
    EXPECT_EQ(d.code, CommandCode::kSetMethod);
    EXPECT_EQ(d.token, 42);
    EXPECT_EQ(d.argument, 2);
    f.fd = true;  // a command may come as an 8-byte FD frame too
    EXPECT_EQ(decode(f, d), Reject::kNone);
  }
  {
    Reply r{3, 9, 2, 2, 0x0637, 0x0021};
    ASSERT_EQ(encode(r, f), Reject::kNone);
    EXPECT_EQ(f.id, 0x590u);
    Reply d;
    ASSERT_EQ(decode(f, d), Reject::kNone);
    EXPECT_EQ(d.statusword, 0x0637);
    EXPECT_EQ(d.faults, 0x0021);
  }
  {
    Emcy e{kEmcyCommunication, 0x11, static_cast<std::uint8_t>(Reject::kWrongLength), 0x181, 7};
    ASSERT_EQ(encode(kFirmwareNode, e, f), Reject::kNone);
    EXPECT_EQ(f.id, 0x090u);
    Emcy d;
    ASSERT_EQ(decode(f, kFirmwareNode, d), Reject::kNone);
    EXPECT_EQ(d.frame_id, 0x181);
    EXPECT_EQ(d.count, 7);
  }
  {
    Heartbeat d;
    ASSERT_EQ(encode(kDriveNode, Heartbeat{kHbOperational}, f), Reject::kNone);
    EXPECT_EQ(f.id, 0x701u);
    ASSERT_EQ(decode(f, kDriveNode, d), Reject::kNone);
    EXPECT_EQ(d.state, kHbOperational);
  }
  {
    Nmt d;
    ASSERT_EQ(encode(Nmt{kNmtStop, 0}, f), Reject::kNone);
    EXPECT_EQ(f.id, 0x000u);
    ASSERT_EQ(decode(f, d), Reject::kNone);
    EXPECT_EQ(d.command, kNmtStop);
  }
}

// Each rule refuses with its own reason, and a refused frame never changes the output.
TEST(CanCodec, EveryRuleRefusesWithItsReason) {
  Frame good;
  ASSERT_EQ(encode(sample_command(), good), Reject::kNone);
  const DriveCommand untouched{};
  auto refuse = [&](Frame f, Reject expected) {
    DriveCommand out{};
    EXPECT_EQ(decode(f, out), expected) << to_string(expected);
    EXPECT_EQ(out.target_torque_uNm, untouched.target_torque_uNm);
    EXPECT_EQ(out.seq, untouched.seq);
  };
  Frame f = good;
  f.id = 0x202;
  refuse(f, Reject::kUnknownId);
  f = good;
  f.fd = false;
  refuse(f, Reject::kWrongFormat);
  f = good;
  f.len = 48;
  refuse(f, Reject::kWrongLength);
  for (std::size_t at : {3u, 6u, 7u, 56u, 63u}) {
    f = good;
    f.data[at] = 1;
    refuse(f, Reject::kReservedNonZero);
  }
  f = good;
  f.data[2] = 0;
  refuse(f, Reject::kBadCounter);
  f.data[2] = 241;
  refuse(f, Reject::kBadCounter);
  f = good;
  put_u16(f, 4, 0x0001);
  refuse(f, Reject::kBadControlword);
  f = good;
  put_i32(f, 8, kMaxTorque_uNm + 1);
  refuse(f, Reject::kTorqueOutOfRange);
  f = good;
  put_i32(f, 52, INT32_MIN);
  refuse(f, Reject::kTorqueOutOfRange);

  // Encoders refuse what the decoder would refuse: nothing bad reaches the wire.
  DriveCommand c = sample_command();
  c.controlword = 0x1234;
  EXPECT_EQ(encode(c, f), Reject::kBadControlword);
  c = sample_command();
  c.torque_offset_uNm[5] = -kMaxTorque_uNm - 1;
  EXPECT_EQ(encode(c, f), Reject::kTorqueOutOfRange);
  c = sample_command();
  c.sync_counter = 0;
  EXPECT_EQ(encode(c, f), Reject::kBadCounter);

  DriveFeedback fb = sample_feedback();
  ASSERT_EQ(encode(fb, f), Reject::kNone);
  Frame g = f;
  g.data[6] = 0x40;  // saturated bit of a seventh joint
  DriveFeedback out;
  EXPECT_EQ(decode(g, out), Reject::kBadMask);
  g = f;
  g.data[7] = 9;
  EXPECT_EQ(decode(g, out), Reject::kReservedNonZero);
  g = f;
  g.len = 24;
  EXPECT_EQ(decode(g, out), Reject::kWrongLength);

  // Torque actual: every rule, and a refused frame leaves the output untouched.
  DriveTorque ta;
  ta.sync_counter = 7;
  ta.torque_actual_uNm = {1, 2, 3, 4, 5, 6};
  ASSERT_EQ(encode(ta, f), Reject::kNone);
  DriveTorque tout;
  tout.seq = 4242;
  g = f;
  g.data[3] = 1;
  EXPECT_EQ(decode(g, tout), Reject::kReservedNonZero);
  g = f;
  g.data[31] = 1;
  EXPECT_EQ(decode(g, tout), Reject::kReservedNonZero);
  g = f;
  g.data[2] = 0;
  EXPECT_EQ(decode(g, tout), Reject::kBadCounter);
  g = f;
  g.data[2] = 241;
  EXPECT_EQ(decode(g, tout), Reject::kBadCounter);
  g = f;
  put_i32(g, 4 + 4 * 5, kMaxTorque_uNm + 1);
  EXPECT_EQ(decode(g, tout), Reject::kTorqueOutOfRange);
  g = f;
  g.fd = false;
  EXPECT_EQ(decode(g, tout), Reject::kWrongFormat);
  g = f;
  g.len = 24;
  EXPECT_EQ(decode(g, tout), Reject::kWrongLength);
  g = f;
  g.id = kDriveFeedbackId;
  EXPECT_EQ(decode(g, tout), Reject::kUnknownId);
  EXPECT_EQ(tout.seq, 4242);
  ta.torque_actual_uNm[0] = -kMaxTorque_uNm - 1;
  EXPECT_EQ(encode(ta, g), Reject::kTorqueOutOfRange);
  ta.torque_actual_uNm[0] = 0;
  ta.sync_counter = 0;
  EXPECT_EQ(encode(ta, g), Reject::kBadCounter);

  Command cmd;
  Frame k;
  ASSERT_EQ(encode(Command{CommandCode::kEnable, 1, 0}, k), Reject::kNone);
  Frame bad = k;
  bad.data[0] = 0x55;
  EXPECT_EQ(decode(bad, cmd), Reject::kUnknownCommand);
  bad = k;
  bad.data[0] = 0;
  EXPECT_EQ(decode(bad, cmd), Reject::kUnknownCommand);
  bad = k;
  bad.data[2] = 1;  // enable takes no argument
  EXPECT_EQ(decode(bad, cmd), Reject::kBadArgument);
  bad = k;
  bad.data[0] = 5;
  bad.data[2] = 3;  // method 3 does not exist
  EXPECT_EQ(decode(bad, cmd), Reject::kBadArgument);
  bad = k;
  bad.data[7] = 1;
  EXPECT_EQ(decode(bad, cmd), Reject::kReservedNonZero);
  bad = k;
  bad.len = 7;
  EXPECT_EQ(decode(bad, cmd), Reject::kWrongLength);
  EXPECT_EQ(encode(Command{static_cast<CommandCode>(9), 0, 0}, k), Reject::kUnknownCommand);

  Sync s;
  Frame sf;
  ASSERT_EQ(encode(Sync{1}, sf), Reject::kNone);
  sf.len = 0;
  EXPECT_EQ(decode(sf, s), Reject::kWrongLength);
  EXPECT_EQ(encode(Sync{0}, sf), Reject::kBadCounter);

  Nmt n;
  Frame nf;
  ASSERT_EQ(encode(Nmt{kNmtStart, 1}, nf), Reject::kNone);
  nf.data[0] = 0x55;
  EXPECT_EQ(decode(nf, n), Reject::kBadNmt);

  Heartbeat hb;
  Frame hf;
  ASSERT_EQ(encode(kDriveNode, Heartbeat{kHbBootUp}, hf), Reject::kNone);
  hf.data[0] = 0x42;
  EXPECT_EQ(decode(hf, kDriveNode, hb), Reject::kBadArgument);
  EXPECT_EQ(decode(hf, kFirmwareNode, hb), Reject::kUnknownId);
}

TEST(CanCodec, TorqueScalingRefusesNonFiniteAndHuge) {
  std::int32_t v = 99;
  EXPECT_EQ(torque_to_uNm(std::numeric_limits<float>::quiet_NaN(), v), Reject::kNonFinite);
  EXPECT_EQ(torque_to_uNm(std::numeric_limits<double>::infinity(), v), Reject::kNonFinite);
  EXPECT_EQ(torque_to_uNm(-std::numeric_limits<float>::infinity(), v), Reject::kNonFinite);
  EXPECT_EQ(torque_to_uNm(1e30f, v), Reject::kTorqueOutOfRange);
  EXPECT_EQ(torque_to_uNm(-20.000001, v), Reject::kTorqueOutOfRange);
  EXPECT_EQ(v, 99);  // refused: untouched
  ASSERT_EQ(torque_to_uNm(std::numeric_limits<float>::denorm_min(), v), Reject::kNone);
  EXPECT_EQ(v, 0);
  ASSERT_EQ(torque_to_uNm(20.0, v), Reject::kNone);
  EXPECT_EQ(v, kMaxTorque_uNm);
  ASSERT_EQ(torque_to_uNm(-1.2345675, v), Reject::kNone);
  EXPECT_EQ(v, -1234568);  // rounds to nearest (half away from zero)
  EXPECT_DOUBLE_EQ(uNm_to_Nm<double>(-1234568), -1.234568);
}

// 10^6 generated float bit patterns per sign (NaN, ±Inf, denormals, huge, ordinary): either
// refused with the right reason or encoded within half a µN·m.
TEST(CanCodec, TorqueScalingOnGeneratedFloats) {
  std::mt19937 rng(7);
  int refused_nonfinite = 0, refused_range = 0, ok = 0;
  for (int i = 0; i < 1'000'000; ++i) {
    const float x = std::bit_cast<float>(static_cast<std::uint32_t>(rng()));
    std::int32_t v = 0;
    const Reject r = torque_to_uNm(x, v);
    if (!std::isfinite(x)) {
      ASSERT_EQ(r, Reject::kNonFinite);
      ++refused_nonfinite;
    } else if (std::abs(static_cast<double>(x)) * 1e6 > kMaxTorque_uNm) {
      ASSERT_EQ(r, Reject::kTorqueOutOfRange);
      ++refused_range;
    } else {
      ASSERT_EQ(r, Reject::kNone);
      ASSERT_LE(std::abs(static_cast<double>(v) - static_cast<double>(x) * 1e6), 0.5);
      ++ok;
    }
  }
  // Random bit patterns: ~0.4 % non-finite, most are huge or tiny.
  EXPECT_GT(refused_nonfinite, 1000);
  EXPECT_GT(refused_range, 1000);
  EXPECT_GT(ok, 1000);
}

namespace {

// Decodes `f` as whatever its id says; on acceptance re-encodes and compares bytes.
void check_canonical(const Frame& f) {
  Frame g;
  switch (f.id) {
    case kSyncId: {
      Sync m;
      if (decode(f, m) == Reject::kNone) {
        ASSERT_EQ(encode(m, g), Reject::kNone);
        ASSERT_EQ(std::memcmp(g.data.data(), f.data.data(), f.len), 0);
      }
      break;
    }
    case kDriveFeedbackId: {
      DriveFeedback m;
      if (decode(f, m) == Reject::kNone) {
        ASSERT_EQ(encode(m, g), Reject::kNone);
        ASSERT_EQ(g.len, f.len);
        ASSERT_EQ(std::memcmp(g.data.data(), f.data.data(), f.len), 0);
      }
      break;
    }
    case kDriveTorqueId: {
      DriveTorque m;
      if (decode(f, m) == Reject::kNone) {
        ASSERT_EQ(encode(m, g), Reject::kNone);
        ASSERT_EQ(g.len, f.len);
        ASSERT_EQ(std::memcmp(g.data.data(), f.data.data(), f.len), 0);
        for (std::size_t j = 0; j < kNumJoints; ++j)
          ASSERT_TRUE(torque_in_range(m.torque_actual_uNm[j]));
      }
      break;
    }
    case kDriveCommandId: {
      DriveCommand m;
      if (decode(f, m) == Reject::kNone) {
        ASSERT_EQ(encode(m, g), Reject::kNone);
        ASSERT_EQ(std::memcmp(g.data.data(), f.data.data(), f.len), 0);
        for (std::size_t j = 0; j < kNumJoints; ++j)
          ASSERT_TRUE(torque_in_range(m.target_torque_uNm[j]));
      }
      break;
    }
    case kFwStatusId: {
      FwStatus m;
      if (decode(f, m) == Reject::kNone) {
        ASSERT_EQ(encode(m, g), Reject::kNone);
        ASSERT_EQ(std::memcmp(g.data.data(), f.data.data(), f.len), 0);
      }
      break;
    }
    case kFwCommandId: {
      Command m;
      if (decode(f, m) == Reject::kNone) {
        ASSERT_EQ(encode(m, g), Reject::kNone);
        ASSERT_EQ(std::memcmp(g.data.data(), f.data.data(), f.len), 0);
      }
      break;
    }
    case kFwReplyId: {
      Reply m;
      if (decode(f, m) == Reject::kNone) {
        ASSERT_EQ(encode(m, g), Reject::kNone);
        ASSERT_EQ(std::memcmp(g.data.data(), f.data.data(), f.len), 0);
      }
      break;
    }
    case kNmtId: {
      Nmt m;
      if (decode(f, m) == Reject::kNone) {
        ASSERT_EQ(encode(m, g), Reject::kNone);
        ASSERT_EQ(std::memcmp(g.data.data(), f.data.data(), f.len), 0);
      }
      break;
    }
    default: {
      Emcy e;
      Heartbeat h;
      if (decode(f, kFirmwareNode, e) == Reject::kNone) {
        ASSERT_EQ(encode(kFirmwareNode, e, g), Reject::kNone);
        ASSERT_EQ(std::memcmp(g.data.data(), f.data.data(), f.len), 0);
      }
      if (decode(f, kDriveNode, h) == Reject::kNone) {
        ASSERT_EQ(encode(kDriveNode, h, g), Reject::kNone);
        ASSERT_EQ(g.data[0], f.data[0]);
      }
      break;
    }
  }
}

}  // namespace

// Random frames on every protocol id, and valid frames with one byte or the length mutated:
// a decoder never reads out of bounds (ASan build), and whatever it accepts is canonical
// (re-encodes to the same bytes), so no field escapes its range check.
TEST(CanCodec, RandomAndMutatedFramesIntoEveryDecoder) {
  const std::uint32_t ids[] = {kNmtId,
                               kSyncId,
                               kDriveFeedbackId,
                               kDriveTorqueId,
                               kDriveCommandId,
                               kFwStatusId,
                               kFwCommandId,
                               kFwReplyId,
                               emcy_id(kFirmwareNode),
                               heartbeat_id(kDriveNode)};
  const std::uint8_t lens[] = {0, 1, 2, 7, 8, 12, 16, 20, 24, 32, 48, 64};
  std::mt19937 rng(11);
  Frame valid[3];
  ASSERT_EQ(encode(sample_command(), valid[0]), Reject::kNone);
  ASSERT_EQ(encode(sample_feedback(), valid[1]), Reject::kNone);
  ASSERT_EQ(encode(Command{CommandCode::kStart, 1, 0}, valid[2]), Reject::kNone);
  for (int i = 0; i < 200'000; ++i) {
    Frame f;
    if (i % 2 == 0) {
      f.id = ids[rng() % std::size(ids)];
      f.len = lens[rng() % std::size(lens)];
      f.fd = (rng() & 1u) != 0u;
      for (auto& b : f.data)
        b = static_cast<std::uint8_t>(rng());
      // Sparse payloads pass the reserved-byte checks more often: exercise the field checks.
      if (i % 4 == 0) {
        for (auto& b : f.data)
          b = (rng() % 4u == 0u) ? b : 0;
      }
    } else {
      f = valid[rng() % 3];
      f.data[rng() % 64] = static_cast<std::uint8_t>(rng());
      if (rng() % 8 == 0)
        f.len = lens[rng() % std::size(lens)];
    }
    check_canonical(f);
    if (HasFatalFailure())
      return;
  }
}

TEST(CanCodec, RejectCountersSaturate) {
  RejectCounters c;
  c.count(Reject::kNone);
  EXPECT_EQ(c.total, 0u);
  c.count(Reject::kWrongLength);
  c.count(Reject::kWrongLength);
  EXPECT_EQ(c.by_reason[static_cast<std::size_t>(Reject::kWrongLength)], 2u);
  c.total = UINT32_MAX;
  c.count(Reject::kUnknownId);
  EXPECT_EQ(c.total, UINT32_MAX);
}

TEST(CanCodec, SequenceTrackerClassifiesAcrossTheWrap) {
  SeqTracker t;
  EXPECT_EQ(t.observe(65534), SeqEvent::kFirst);
  EXPECT_EQ(t.observe(65535), SeqEvent::kInOrder);
  EXPECT_EQ(t.observe(0), SeqEvent::kInOrder);  // wraps
  EXPECT_EQ(t.observe(0), SeqEvent::kDuplicate);
  EXPECT_EQ(t.observe(4), SeqEvent::kGap);
  EXPECT_EQ(t.lost, 3u);
  EXPECT_EQ(t.observe(2), SeqEvent::kOld);  // reordered / late
  EXPECT_EQ(t.observe(5), SeqEvent::kInOrder);
  EXPECT_EQ(t.duplicates, 1u);
  EXPECT_EQ(t.old, 1u);
}

TEST(CanCodec, SyncCounterRunsOneTo240) {
  EXPECT_EQ(next_sync_counter(0), 1);
  EXPECT_EQ(next_sync_counter(1), 2);
  EXPECT_EQ(next_sync_counter(239), 240);
  EXPECT_EQ(next_sync_counter(240), 1);
}

// Hand-counted frames (bus_load.hpp's rules) and the protocol's budget.
TEST(CanBusLoad, FrameBitsMatchHandCounts) {
  // Classic, 11-bit id: 8 bytes = 111 bits + 24 worst-case stuff bits = 135 (Davis et al.).
  EXPECT_EQ(classic_frame_bits(8).nominal, 135u);
  EXPECT_EQ(classic_frame_bits(0).nominal, 55u);  // 47 + floor(33/4)
  EXPECT_EQ(classic_frame_bits(1).nominal, 65u);  // SYNC with its counter
  // CAN FD, 64 bytes: nominal 17 + 4 stuff + 13 tail; data 5 + 512 + 129 stuff + 32 CRC field.
  EXPECT_EQ(fd_frame_bits(64).nominal, 34u);
  EXPECT_EQ(fd_frame_bits(64).data, 678u);
  // 8 bytes uses CRC-17 (27 bits with its fixed stuff bits): 5 + 64 + 17 + 27 = 113.
  EXPECT_EQ(fd_frame_bits(8).data, 113u);
  EXPECT_EQ(fd_frame_bits(16).data, 5u + 128u + 33u + 27u);
  EXPECT_EQ(fd_frame_bits(20).data, 5u + 160u + 41u + 32u);  // CRC-21 above 16 bytes
  // Without bit-rate switch it is all nominal.
  EXPECT_EQ(fd_frame_bits(64, false).nominal, 34u + 678u);
  EXPECT_NEAR(frame_time_s(fd_frame_bits(64), kFd1M5M), 34e-6 + 678 * 0.2e-6, 1e-12);
  EXPECT_TRUE(valid_fd_length(kDriveCommandLen));
  EXPECT_TRUE(valid_fd_length(kDriveFeedbackLen));
  EXPECT_TRUE(valid_fd_length(kFwStatusLen));
}

TEST(CanBusLoad, ChosenMappingFitsCanFdAtHalfLoad) {
  const double fd = bus_load(kChosenMapping.data(), kChosenMapping.size(), kFd1M5M);
  EXPECT_LE(fd, 0.50);
  EXPECT_GT(fd, 0.30);  // 35.0 % (docs/protocol.md)
  // With the torque-actual TPDO2 of identification runs: one more 32-byte FD frame per tick.
  const double ident =
      bus_load(kIdentificationMapping.data(), kIdentificationMapping.size(), kFd1M5M);
  EXPECT_NEAR(ident - fd, 1000.0 * item_time_s({"", kDriveTorqueLen, true, 1.0}, kFd1M5M), 1e-12);
  EXPECT_NEAR(ident - fd, 0.1056, 0.0005);  // 105.6 µs per ms
  EXPECT_LE(ident, 0.50);                   // 45.5 %
  // Classic CAN with the minimal mapping (4-byte positions, 2-byte torques) is over 100 % in
  // the worst case (docs/protocol.md)...
  EXPECT_GT(bus_load(kMinimalClassic.data(), kMinimalClassic.size(), kClassic1M), 1.0);
  // ...and about 90 % before stuffing: 47 + 6·(47 + 32) + 6·(47 + 16) bits per ms.
  EXPECT_NEAR((47.0 + 6 * 79.0 + 6 * 63.0) / 1000.0, 0.90, 0.005);
  // Six single-axis drives do not fit either bus.
  EXPECT_GT(bus_load(kPerAxisClassic.data(), kPerAxisClassic.size(), kClassic1M), 1.0);
  EXPECT_GT(bus_load(kPerAxisFd.data(), kPerAxisFd.size(), kFd1M5M), 0.5);
}

// ---- Set payload (0x610 code 0x08, FD 48): the load data as scaled integers ----

namespace {

Frame payload_frame(std::uint8_t token, const robot::Payload& p) {
  Command c{CommandCode::kSetPayload, token, 0, {}};
  EXPECT_EQ(payload_to_wire(p, c.payload), Reject::kNone);
  Frame f;
  EXPECT_EQ(encode(c, f), Reject::kNone);
  return f;
}

std::string hex(const Frame& f) {
  std::string s;
  char b[3];
  for (std::size_t i = 0; i < f.len; ++i) {
    std::snprintf(b, sizeof b, "%02X", f.data[i]);
    s += b;
  }
  return s;
}

}  // namespace

TEST(CanCodec, SetPayloadRoundTripsItsScaledIntegers) {
  const robot::Payload p = robot::payload_of(robot::nominal());
  const Frame f = payload_frame(1, p);
  EXPECT_EQ(f.id, 0x610u);
  EXPECT_TRUE(f.fd);
  EXPECT_EQ(f.len, 48);
  // The example of docs/protocol.md: cansend vcan0 610##1<these bytes>.
  EXPECT_EQ(hex(f),
            "08010000B80B0000000000000000000052030000800C0000800C0000800C00000000000000000000"
            "0000000000000000");
  Command d;
  ASSERT_EQ(decode(f, d), Reject::kNone);
  EXPECT_EQ(d.code, CommandCode::kSetPayload);
  EXPECT_EQ(d.token, 1);
  EXPECT_EQ(d.payload.mass_g, 3000u);
  EXPECT_EQ(d.payload.com_0p1mm[2], 850);
  EXPECT_EQ(d.payload.inertia_1e6kgm2[0], 3200);
  const robot::Payload back = payload_from_wire(d.payload);
  EXPECT_DOUBLE_EQ(back.mass_kg, 3.0);
  EXPECT_NEAR(back.com_m.z(), 0.085, 1e-15);
  EXPECT_NEAR(back.inertia_com_kgm2(1, 1), 0.0032, 1e-18);
  EXPECT_EQ(back.inertia_com_kgm2, back.inertia_com_kgm2.transpose());
  EXPECT_EQ(robot::validate_payload(back), robot::PayloadError::kOk);
  // Products of inertia and negative coordinates keep their sign and place.
  robot::Payload q = p;
  q.com_m = Vec3<double>(-0.0123, 0.0456, 0.1);
  q.inertia_com_kgm2(0, 1) = q.inertia_com_kgm2(1, 0) = -2.5e-4;
  q.inertia_com_kgm2(1, 2) = q.inertia_com_kgm2(2, 1) = 1.0e-4;
  ASSERT_EQ(decode(payload_frame(2, q), d), Reject::kNone);
  const robot::Payload qb = payload_from_wire(d.payload);
  EXPECT_LT((qb.com_m - q.com_m).cwiseAbs().maxCoeff(), 0.5e-4);
  EXPECT_LT((qb.inertia_com_kgm2 - q.inertia_com_kgm2).cwiseAbs().maxCoeff(), 0.5e-6);
}

TEST(CanCodec, SetPayloadFramesAreRefusedForEveryMalformation) {
  const Frame good = payload_frame(3, robot::payload_of(robot::nominal()));
  Command out;
  out.token = 0x77;
  Frame bad = good;
  bad.fd = false;  // classic cannot carry 48 bytes
  EXPECT_EQ(decode(bad, out), Reject::kWrongFormat);
  bad = good;
  bad.len = 8;  // the 8-byte command shape with code 8
  EXPECT_EQ(decode(bad, out), Reject::kWrongLength);
  bad = good;
  bad.len = 64;
  EXPECT_EQ(decode(bad, out), Reject::kWrongLength);
  bad = good;
  bad.data[3] = 1;  // reserved
  EXPECT_EQ(decode(bad, out), Reject::kReservedNonZero);
  bad = good;
  bad.data[46] = 1;  // padding
  EXPECT_EQ(decode(bad, out), Reject::kReservedNonZero);
  bad = good;
  bad.data[2] = 1;  // set payload takes no argument
  EXPECT_EQ(decode(bad, out), Reject::kBadArgument);
  // Another command in a 48-byte frame is not a command of this protocol.
  bad = good;
  bad.data[0] = static_cast<std::uint8_t>(CommandCode::kEnable);
  EXPECT_EQ(decode(bad, out), Reject::kWrongLength);
  EXPECT_EQ(out.token, 0x77);  // every refusal left the output alone
  // Any scaled value decodes (validation is the controller's, answered in the reply).
  bad = good;
  put_u32(bad, 4, 0xFFFFFFFFu);
  put_i32(bad, 20, -5);
  ASSERT_EQ(decode(bad, out), Reject::kNone);
  EXPECT_EQ(out.payload.mass_g, 0xFFFFFFFFu);
  EXPECT_NE(robot::validate_payload(payload_from_wire(out.payload)), robot::PayloadError::kOk);
}

TEST(CanCodec, PayloadToWireRefusesWhatTheFieldsCannotHold) {
  PayloadWire w;
  w.mass_g = 123;
  robot::Payload p = robot::payload_of(robot::nominal());
  p.mass_kg = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(payload_to_wire(p, w), Reject::kNonFinite);
  p = robot::payload_of(robot::nominal());
  p.com_m.x() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(payload_to_wire(p, w), Reject::kNonFinite);
  p = robot::payload_of(robot::nominal());
  p.mass_kg = -1.0;
  EXPECT_EQ(payload_to_wire(p, w), Reject::kBadArgument);
  p = robot::payload_of(robot::nominal());
  p.inertia_com_kgm2(2, 2) = 3000.0;  // 3e9 µkg·m² does not fit an i32
  EXPECT_EQ(payload_to_wire(p, w), Reject::kBadArgument);
  p = robot::payload_of(robot::nominal());
  p.com_m.y() = -3.0e5;  // beyond the i32 of 0.1 mm (±214.7 km)
  EXPECT_EQ(payload_to_wire(p, w), Reject::kBadArgument);
  EXPECT_EQ(w.mass_g, 123u);  // untouched by every refusal
  // The result codes of the reply cover the controller's refusals.
  EXPECT_EQ(kMaxRefusalCode, static_cast<std::uint8_t>(control::kLastRefusal));
}
