// The UART framing of CAN frames (node/serial_frame.hpp): round trips of every classic and FD
// length, the marker never inside a frame, resynchronisation after garbage and after a cut
// frame, each drop reason counted exactly once, arbitrary chunking, and a single bit flipped
// anywhere in an encoded frame never delivered as a frame.
#include <gtest/gtest.h>

#include <cstdint>
#include <random>
#include <vector>

#include "ffdrive/node/serial_frame.hpp"

using namespace ffdrive;
using node::SerialDecodeStats;
using node::SerialFrameDecoder;

namespace {

constexpr std::uint8_t kFdLengths[] = {12, 16, 20, 24, 32, 48, 64};

std::uint32_t next(std::mt19937& rng);

hal::CanFrame make_frame(std::uint32_t id, std::uint8_t len, bool fd, std::uint32_t seed) {
  hal::CanFrame f;
  f.id = id;
  f.len = len;
  f.fd = fd;
  std::mt19937 rng(seed);
  for (std::size_t i = 0; i < len; ++i)
    f.data[i] = static_cast<std::uint8_t>(next(rng));
  return f;
}

std::vector<std::uint8_t> encode(const hal::CanFrame& f) {
  std::vector<std::uint8_t> out(node::kSerialMaxEncodedBytes);
  const std::size_t n = node::encode_serial_frame(f, out.data(), out.size());
  out.resize(n);
  return out;
}

std::uint32_t next(std::mt19937& rng) {
  return static_cast<std::uint32_t>(rng());
}

bool same(const hal::CanFrame& a, const hal::CanFrame& b) {
  return a.id == b.id && a.len == b.len && a.fd == b.fd && a.data == b.data;
}

// Feeds every byte; returns the frames delivered.
std::vector<hal::CanFrame> feed_all(SerialFrameDecoder& d, const std::vector<std::uint8_t>& in) {
  std::vector<hal::CanFrame> got;
  hal::CanFrame f;
  for (std::uint8_t b : in) {
    if (d.feed(b, f))
      got.push_back(f);
  }
  return got;
}

void append(std::vector<std::uint8_t>& to, const std::vector<std::uint8_t>& from) {
  to.insert(to.end(), from.begin(), from.end());
}

// Every counter but `frames` zero.
bool no_drops(const SerialDecodeStats& s) {
  return s.dropped_frames() == 0 && s.garbage_bytes == 0;
}

// A frame's body with a chosen header and CRC, COBS-encoded by hand-rolled independent code
// (not encode_serial_frame), for frames the encoder refuses to make.
std::vector<std::uint8_t> raw_frame(std::vector<std::uint8_t> body, bool good_crc = true) {
  std::uint16_t crc = node::crc16_ccitt(body.data(), body.size());
  if (!good_crc)
    crc = static_cast<std::uint16_t>(crc ^ 0x0100u);
  body.push_back(static_cast<std::uint8_t>(crc & 0xFFu));
  body.push_back(static_cast<std::uint8_t>(crc >> 8));
  std::vector<std::uint8_t> out{0x00};
  std::size_t code_at = out.size();
  out.push_back(0);
  for (std::uint8_t b : body) {
    if (b == 0) {
      out[code_at] = static_cast<std::uint8_t>(out.size() - code_at);
      code_at = out.size();
      out.push_back(0);
    } else {
      out.push_back(b);
    }
  }
  out[code_at] = static_cast<std::uint8_t>(out.size() - code_at);
  return out;
}

}  // namespace

TEST(SerialFrameCrc, CcittFalseCheckValue) {
  const std::uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  EXPECT_EQ(node::crc16_ccitt(check, sizeof check), 0x29B1u);
  static_assert(node::crc16_ccitt(nullptr, 0) == 0xFFFFu);
  // The table step equals the 8-shift step for every CRC state and every byte (16.7 million).
  for (unsigned crc = 0; crc < 0x10000u; ++crc)
    for (unsigned b = 0; b < 256u; ++b)
      ASSERT_EQ(
          node::crc16_ccitt_update(static_cast<std::uint16_t>(crc), static_cast<std::uint8_t>(b)),
          node::crc16_ccitt_update_bitwise(static_cast<std::uint16_t>(crc),
                                           static_cast<std::uint8_t>(b)))
          << "crc " << crc << " byte " << b;
}

TEST(SerialFrame, RoundTripEveryClassicAndFdLength) {
  std::vector<hal::CanFrame> frames;
  for (std::uint8_t len = 0; len <= 8; ++len) {
    frames.push_back(make_frame(0x100u + len, len, false, len));
    frames.push_back(make_frame(0x200u + len, len, true, 100u + len));
  }
  for (std::uint8_t len : kFdLengths)
    frames.push_back(make_frame(0x7FFu - len, len, true, len));
  // Identifiers at the edges, and payloads full of the marker byte (every one must be stuffed).
  hal::CanFrame zeros = make_frame(0x000, 64, true, 0);
  zeros.data.fill(0x00);
  frames.push_back(zeros);
  hal::CanFrame ffs = make_frame(0x7FF, 8, false, 0);
  for (std::size_t i = 0; i < 8; ++i)
    ffs.data[i] = 0xFF;
  frames.push_back(ffs);

  for (const hal::CanFrame& f : frames) {
    const std::vector<std::uint8_t> bytes = encode(f);
    ASSERT_EQ(bytes.size(), node::serial_encoded_size(f)) << "len " << int(f.len);
    ASSERT_LE(bytes.size(), node::kSerialMaxEncodedBytes);
    EXPECT_EQ(bytes[0], node::kSerialMarker);
    for (std::size_t i = 1; i < bytes.size(); ++i)
      ASSERT_NE(bytes[i], node::kSerialMarker) << "marker inside the frame at " << i;
    SerialFrameDecoder d;
    const std::vector<hal::CanFrame> got = feed_all(d, bytes);
    ASSERT_EQ(got.size(), 1u) << "len " << int(f.len) << " fd " << f.fd;
    EXPECT_TRUE(same(got[0], f)) << "len " << int(f.len) << " fd " << f.fd;
    EXPECT_EQ(d.stats().frames, 1u);
    EXPECT_TRUE(no_drops(d.stats()));
  }
}

TEST(SerialFrame, DeliversAtTheLastByteOfTheFrame) {
  const hal::CanFrame f = make_frame(0x181, 8, false, 7);
  const std::vector<std::uint8_t> bytes = encode(f);
  SerialFrameDecoder d;
  hal::CanFrame out;
  for (std::size_t i = 0; i + 1 < bytes.size(); ++i)
    ASSERT_FALSE(d.feed(bytes[i], out)) << i;
  EXPECT_TRUE(d.feed(bytes.back(), out));
  EXPECT_TRUE(same(out, f));
}

TEST(SerialFrame, EncoderRefusesWhatCanCannotCarry) {
  std::vector<std::uint8_t> buf(node::kSerialMaxEncodedBytes, 0xAB);
  EXPECT_EQ(node::encode_serial_frame(make_frame(0x800, 8, false, 1), buf.data(), buf.size()), 0u);
  EXPECT_EQ(node::encode_serial_frame(make_frame(0x100, 9, false, 1), buf.data(), buf.size()), 0u);
  EXPECT_EQ(node::encode_serial_frame(make_frame(0x100, 13, true, 1), buf.data(), buf.size()), 0u);
  EXPECT_EQ(node::encode_serial_frame(make_frame(0x100, 65, true, 1), buf.data(), buf.size()), 0u);
  const hal::CanFrame f = make_frame(0x100, 8, false, 1);
  EXPECT_EQ(node::encode_serial_frame(f, buf.data(), node::serial_encoded_size(f) - 1), 0u);
  for (std::uint8_t b : buf)
    EXPECT_EQ(b, 0xAB);  // nothing written by a refusal
}

TEST(SerialFrame, IdleMarkersAreNeitherFramesNorDrops) {
  SerialDecodeStats s;
  {
    SerialFrameDecoder d;
    std::vector<std::uint8_t> in(10, 0x00);
    append(in, encode(make_frame(0x10, 3, false, 3)));
    in.insert(in.end(), 5, 0x00);
    EXPECT_EQ(feed_all(d, in).size(), 1u);
    s = d.stats();
  }
  EXPECT_EQ(s.frames, 1u);
  EXPECT_TRUE(no_drops(s));
}

TEST(SerialFrame, ResynchronisesAfterRandomGarbage) {
  std::mt19937 rng(42);
  for (int trial = 0; trial < 200; ++trial) {
    SerialFrameDecoder d;
    std::vector<std::uint8_t> in;
    const std::size_t n = next(rng) % 300;
    for (std::size_t i = 0; i < n; ++i)
      in.push_back(static_cast<std::uint8_t>(next(rng)));
    const hal::CanFrame a = make_frame(next(rng) & 0x7FFu, 8, false, next(rng));
    const hal::CanFrame b = make_frame(next(rng) & 0x7FFu, 64, true, next(rng));
    append(in, encode(a));
    append(in, encode(b));
    const std::vector<hal::CanFrame> got = feed_all(d, in);
    // Garbage may complete a frame only with a valid CRC over a legal header: it must not be
    // either of ours; ours come out last and intact.
    ASSERT_GE(got.size(), 2u) << "trial " << trial;
    EXPECT_TRUE(same(got[got.size() - 2], a)) << "trial " << trial;
    EXPECT_TRUE(same(got.back(), b)) << "trial " << trial;
  }
}

TEST(SerialFrame, ResynchronisesAfterATruncatedFrame) {
  const hal::CanFrame a = make_frame(0x123, 64, true, 5);
  const hal::CanFrame b = make_frame(0x321, 8, false, 6);
  const std::vector<std::uint8_t> ea = encode(a);
  for (std::size_t cut = 2; cut < ea.size(); ++cut) {  // marker and at least one byte
    SerialFrameDecoder d;
    std::vector<std::uint8_t> in(ea.begin(), ea.begin() + static_cast<std::ptrdiff_t>(cut));
    append(in, encode(b));
    const std::vector<hal::CanFrame> got = feed_all(d, in);
    ASSERT_EQ(got.size(), 1u) << "cut at " << cut;
    EXPECT_TRUE(same(got[0], b));
    EXPECT_EQ(d.stats().truncated, 1u) << "cut at " << cut;
    EXPECT_EQ(d.stats().dropped_frames(), 1u) << "cut at " << cut;
  }
}

TEST(SerialFrame, EachDropReasonCountedExactly) {
  const hal::CanFrame good = make_frame(0x200, 8, false, 9);
  struct Case {
    const char* what;
    std::vector<std::uint8_t> bytes;
    std::uint32_t SerialDecodeStats::*counter;
  };
  std::vector<Case> cases;
  // Length above 64.
  cases.push_back({"length 65", raw_frame({65, 0x00, 0x01, 0x01}), &SerialDecodeStats::bad_length});
  // Classic frame longer than 8.
  {
    std::vector<std::uint8_t> body{12, 0x00, 0x01, 0x00};
    body.insert(body.end(), 12, 0x55);
    cases.push_back({"classic 12", raw_frame(body), &SerialDecodeStats::bad_length});
  }
  // FD lengths without a DLC.
  for (int odd : {9, 10, 11, 13, 33, 63}) {
    const auto len = static_cast<std::uint8_t>(odd);
    std::vector<std::uint8_t> body{len, 0x00, 0x01, node::kSerialFlagFd};
    body.insert(body.end(), len, 0x66);
    cases.push_back({"fd odd length", raw_frame(body), &SerialDecodeStats::bad_fd_length});
  }
  // Identifier above 11 bits; reserved flag bits.
  cases.push_back({"id 0x800", raw_frame({0, 0x00, 0x08, 0x00}), &SerialDecodeStats::bad_header});
  cases.push_back({"flags 0x02", raw_frame({0, 0x10, 0x01, 0x02}), &SerialDecodeStats::bad_header});
  cases.push_back({"flags 0x80", raw_frame({0, 0x10, 0x01, 0x81}), &SerialDecodeStats::bad_header});
  // Wrong CRC.
  {
    std::vector<std::uint8_t> body{4, 0x34, 0x02, 0x00, 1, 2, 3, 4};
    cases.push_back({"crc", raw_frame(body, false), &SerialDecodeStats::bad_check});
  }
  // A COBS run longer than the frame: the first code byte promises 254 literal bytes.
  cases.push_back({"run 254", {0x00, 0xFF, 0x01, 0x02}, &SerialDecodeStats::overlong});
  // Length 0 announced while the COBS runs carry a fifth header byte: the run with the CRC
  // reaches past the 6 body bytes length 0 allows.
  cases.push_back(
      {"run past the end", raw_frame({0, 0x10, 0x01, 0x00, 0x42}), &SerialDecodeStats::overlong});
  // The first run goes on past the 7 body bytes a length of 1 announces (caught at the last
  // body byte, before the CRC is compared).
  cases.push_back({"first run past the end",
                   {0x00, 0x0A, 0x01, 0x10, 0x01, 0x01, 0x55, 0x11, 0x22, 0x33, 0x44},
                   &SerialDecodeStats::overlong});
  // A marker in the middle.
  {
    std::vector<std::uint8_t> e = encode(make_frame(0x55, 8, false, 2));
    e.resize(6);
    cases.push_back({"truncated", e, &SerialDecodeStats::truncated});
  }

  for (const Case& c : cases) {
    SerialFrameDecoder d;
    std::vector<std::uint8_t> in = c.bytes;
    append(in, encode(good));
    const std::vector<hal::CanFrame> got = feed_all(d, in);
    ASSERT_EQ(got.size(), 1u) << c.what;
    EXPECT_TRUE(same(got[0], good)) << c.what;
    const SerialDecodeStats& s = d.stats();
    EXPECT_EQ(s.*(c.counter), 1u) << c.what;
    EXPECT_EQ(s.dropped_frames(), 1u) << c.what << ": exactly one drop, of this reason";
    EXPECT_EQ(s.frames, 1u) << c.what;
  }
}

TEST(SerialFrame, GarbageBytesBeforeAMarkerAreCounted) {
  SerialFrameDecoder d;
  std::vector<std::uint8_t> in{0x11, 0x22, 0x33};
  append(in, encode(make_frame(0x7, 1, false, 1)));
  in.push_back(0x44);  // after a complete frame: outside any frame again
  EXPECT_EQ(feed_all(d, in).size(), 1u);
  EXPECT_EQ(d.stats().garbage_bytes, 4u);
  EXPECT_EQ(d.stats().dropped_frames(), 0u);
}

TEST(SerialFrame, FrameSplitAcrossArbitraryChunks) {
  std::vector<hal::CanFrame> sent;
  std::vector<std::uint8_t> stream;
  std::mt19937 rng(7);
  for (int k = 0; k < 300; ++k) {
    const bool fd = (next(rng) & 1u) != 0u;
    const std::uint8_t len =
        fd ? kFdLengths[next(rng) % 7] : static_cast<std::uint8_t>(next(rng) % 9);
    sent.push_back(make_frame(next(rng) & 0x7FFu, len, fd, next(rng)));
    append(stream, encode(sent.back()));
  }
  for (std::size_t max_chunk : {1u, 2u, 3u, 7u, 64u, 71u, 72u, 73u, 1000u}) {
    SerialFrameDecoder d;
    std::vector<hal::CanFrame> got;
    std::size_t pos = 0;
    while (pos < stream.size()) {
      // A chunk as a read() might return it: 1..max_chunk bytes, fed and then put aside.
      const std::size_t n = std::min(stream.size() - pos, 1 + next(rng) % max_chunk);
      const std::vector<std::uint8_t> chunk(stream.begin() + static_cast<std::ptrdiff_t>(pos),
                                            stream.begin() + static_cast<std::ptrdiff_t>(pos + n));
      for (const hal::CanFrame& f : feed_all(d, chunk))
        got.push_back(f);
      pos += n;
    }
    ASSERT_EQ(got.size(), sent.size()) << "chunks up to " << max_chunk;
    for (std::size_t i = 0; i < sent.size(); ++i)
      ASSERT_TRUE(same(got[i], sent[i])) << "frame " << i << ", chunks up to " << max_chunk;
    EXPECT_TRUE(no_drops(d.stats()));
  }
}

TEST(SerialFrame, EverySingleBitFlipIsRefused) {
  std::vector<hal::CanFrame> frames;
  for (std::uint8_t len = 0; len <= 8; ++len)
    frames.push_back(make_frame(0x0F0u + len, len, false, 50u + len));
  for (std::uint8_t len : kFdLengths)
    frames.push_back(make_frame(0x700u + len, len, true, 60u + len));
  hal::CanFrame zeros = make_frame(0x100, 16, true, 0);
  zeros.data.fill(0);  // many code bytes
  frames.push_back(zeros);
  const hal::CanFrame next = make_frame(0x42, 8, false, 99);
  std::size_t cases = 0;
  for (const hal::CanFrame& f : frames) {
    const std::vector<std::uint8_t> bytes = encode(f);
    for (std::size_t at = 0; at < bytes.size(); ++at) {
      for (int bit = 0; bit < 8; ++bit) {
        std::vector<std::uint8_t> bad = bytes;
        bad[at] = static_cast<std::uint8_t>(bad[at] ^ (1u << bit));
        // A clean line before (so a flipped marker leaves the decoder hunting) and a good
        // frame after: the flipped frame must not come out, the next one must.
        SerialFrameDecoder d;
        std::vector<std::uint8_t> in = bad;
        append(in, encode(next));
        const std::vector<hal::CanFrame> got = feed_all(d, in);
        ASSERT_EQ(got.size(), 1u) << "len " << int(f.len) << " byte " << at << " bit " << bit;
        EXPECT_TRUE(same(got[0], next)) << "byte " << at << " bit " << bit;
        // Refused and accounted for: a drop, or (a flipped marker) garbage bytes.
        EXPECT_GE(d.stats().dropped_frames() + d.stats().garbage_bytes, 1u)
            << "byte " << at << " bit " << bit;
        ++cases;
      }
    }
  }
  EXPECT_GT(cases, 3000u);
}

TEST(SerialFrame, LongRandomStreamNeverDeliversAnIllegalFrame) {
  std::mt19937 rng(1234);
  SerialFrameDecoder d;
  hal::CanFrame f;
  std::uint32_t delivered = 0;
  for (int i = 0; i < 2'000'000; ++i) {
    // Biased towards markers and small code bytes so frames start and run often.
    const std::uint32_t r = next(rng);
    const std::uint8_t b = (r & 0xF) == 0 ? 0x00 : static_cast<std::uint8_t>(r >> 8);
    if (d.feed(b, f)) {
      ++delivered;
      ASSERT_TRUE(node::serial_frame_legal(f));
      for (std::size_t k = f.len; k < f.data.size(); ++k)
        ASSERT_EQ(f.data[k], 0u);
    }
  }
  // Counters add up: every delivered frame counted, nothing counted twice as both.
  EXPECT_EQ(d.stats().frames, delivered);
}
