// The versioned parameter file (firmware/include/ffdrive/params/param_file.hpp): a valid file
// round-trips bit-exactly; truncated, over-long, bit-flipped, wrong-version, wrong-robot and
// non-finite files are refused with their own code and message, and the parameters in force
// stay as they were. Also the host reader (sim/ident_io.hpp) and the generated header.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "ffdrive/params/compiled_params.hpp"
#include "ffdrive/params/param_file.hpp"
#include "ffdrive/sim/ident_io.hpp"

using namespace ffdrive;
using params::ParamError;

namespace {

params::ParamSet sample_set() {
  robot::StdParams pi = robot::standard_parameters(robot::nominal());
  pi(3) = -1.25e-3;  // any values, also negative ones, must survive bit-exactly
  return params::ParamSet::from(params::identity_of(robot::nominal()), pi, params::kFlagIdentified);
}

std::vector<std::uint8_t> bytes_of(const params::ParamSet& s) {
  std::vector<std::uint8_t> b(params::kFileSize);
  EXPECT_EQ(params::write_param_file(s, b.data(), b.size()), params::kFileSize);
  return b;
}

void refresh_crc(std::vector<std::uint8_t>& b) {
  const std::uint32_t c = params::crc32(b.data(), params::kCrcOffset);
  for (int k = 0; k < 4; ++k)
    b[params::kCrcOffset + static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(c >> (8 * k));
}

ParamError parse(const std::vector<std::uint8_t>& b, params::ParamSet& out) {
  return params::parse_param_file(b.data(), b.size(), params::identity_of(robot::nominal()), out);
}

}  // namespace

TEST(ParamFile, Crc32MatchesTheStandardCheckValue) {
  const char* s = "123456789";
  EXPECT_EQ(params::crc32(reinterpret_cast<const std::uint8_t*>(s), 9), 0xCBF43926u);
  EXPECT_EQ(params::crc32(nullptr, 0), 0u);
}

TEST(ParamFile, RoundTripIsBitExact) {
  const params::ParamSet in = sample_set();
  const auto b = bytes_of(in);
  EXPECT_EQ(std::memcmp(b.data(), "FFDP", 4), 0);
  params::ParamSet out;
  ASSERT_EQ(parse(b, out), ParamError::kOk);
  for (std::size_t i = 0; i < params::kNumParams; ++i) {
    EXPECT_EQ(std::memcmp(&in.pi[i], &out.pi[i], sizeof(double)), 0) << i;
  }
  EXPECT_EQ(out.flags, params::kFlagIdentified);
  EXPECT_EQ(out.identity.fingerprint, params::robot_fingerprint(robot::nominal()));
  EXPECT_STREQ(out.identity.name.data(), params::kRobotName);
  EXPECT_EQ(params::write_param_file(in, nullptr, 1000), 0u);
  std::uint8_t small[100];
  EXPECT_EQ(params::write_param_file(in, small, sizeof small), 0u);
}

TEST(ParamFile, EveryTruncationIsRefused) {
  const auto b = bytes_of(sample_set());
  params::ParamSet out;
  for (std::size_t n = 0; n < params::kFileSize; ++n) {
    const ParamError e =
        params::parse_param_file(b.data(), n, params::identity_of(robot::nominal()), out);
    EXPECT_EQ(e, ParamError::kTruncated) << n;
  }
  std::vector<std::uint8_t> longer = b;
  longer.push_back(0);
  EXPECT_EQ(parse(longer, out), ParamError::kTooLong);
  EXPECT_EQ(params::parse_param_file(nullptr, 720, params::identity_of(robot::nominal()), out),
            ParamError::kNullBuffer);
}

TEST(ParamFile, EverySingleBitFlipIsRefused) {
  const auto good = bytes_of(sample_set());
  params::ParamSet out;
  int refused = 0;
  for (std::size_t byte = 0; byte < params::kFileSize; ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      std::vector<std::uint8_t> b = good;
      b[byte] = static_cast<std::uint8_t>(b[byte] ^ (1u << bit));
      const ParamError e = parse(b, out);
      EXPECT_NE(e, ParamError::kOk) << "byte " << byte << " bit " << bit;
      refused += e != ParamError::kOk;
    }
  }
  EXPECT_EQ(refused, static_cast<int>(params::kFileSize * 8));
}

TEST(ParamFile, MismatchesGetTheirOwnCode) {
  params::ParamSet out;
  {
    auto b = bytes_of(sample_set());
    b[0] = 'X';
    EXPECT_EQ(parse(b, out), ParamError::kBadMagic);
  }
  {
    auto b = bytes_of(sample_set());
    b[4] = 2;  // format version 2, CRC recomputed: a well-formed file of an unknown format
    refresh_crc(b);
    EXPECT_EQ(parse(b, out), ParamError::kUnsupportedFormat);
  }
  {
    auto b = bytes_of(sample_set());
    b[6] = 7;  // layout version
    refresh_crc(b);
    EXPECT_EQ(parse(b, out), ParamError::kLayoutMismatch);
  }
  {
    auto b = bytes_of(sample_set());
    b[10] = 13;  // params per joint
    refresh_crc(b);
    EXPECT_EQ(parse(b, out), ParamError::kLayoutMismatch);
  }
  {
    auto b = bytes_of(sample_set());
    b[12] = 'g';  // another robot's name
    refresh_crc(b);
    EXPECT_EQ(parse(b, out), ParamError::kRobotNameMismatch);
  }
  {
    auto b = bytes_of(sample_set());
    b[12 + 20] = 'x';  // garbage after the NUL terminator
    refresh_crc(b);
    EXPECT_EQ(parse(b, out), ParamError::kBadName);
  }
  {
    auto b = bytes_of(sample_set());
    b[40] = 0x80;  // reserved flag
    refresh_crc(b);
    EXPECT_EQ(parse(b, out), ParamError::kBadFlags);
  }
  {
    // Same name, other kinematics: a file identified on an arm with another a2 is refused.
    robot::Description other = robot::nominal();
    other.dh[2].a_m = 0.26;
    params::ParamSet s = sample_set();
    s.identity = params::identity_of(other);
    EXPECT_EQ(parse(bytes_of(s), out), ParamError::kFingerprintMismatch);
    robot::Description gears = robot::nominal();
    gears.drives[5].gear_ratio = 100.0;
    EXPECT_NE(params::robot_fingerprint(gears), params::robot_fingerprint(robot::nominal()));
  }
  for (double bad :
       {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity(),
        -std::numeric_limits<double>::infinity()}) {
    params::ParamSet s = sample_set();
    s.pi[17] = bad;
    EXPECT_EQ(parse(bytes_of(s), out), ParamError::kNonFinite);
  }
  {
    auto b = bytes_of(sample_set());
    b[params::kCrcOffset] ^= 0x01;  // the CRC itself corrupted
    EXPECT_EQ(parse(b, out), ParamError::kCrcMismatch);
  }
}

TEST(ParamFile, EveryCodeHasItsOwnMessage) {
  std::set<std::string> seen;
  for (int c = 0; c <= static_cast<int>(ParamError::kNullBuffer); ++c) {
    const std::string m = params::to_string(static_cast<ParamError>(c));
    EXPECT_FALSE(m.empty());
    EXPECT_TRUE(seen.insert(m).second) << m;
  }
}

TEST(ParamStore, RefusedFilesLeaveTheParametersInForce) {
  const params::ParamSet initial = params::ParamSet::from(
      params::identity_of(robot::nominal()), robot::standard_parameters(robot::nominal()), 0);
  params::ParamStore store(params::identity_of(robot::nominal()), initial);
  auto good = bytes_of(sample_set());
  auto corrupt = good;
  corrupt[100] ^= 0x10;
  EXPECT_EQ(store.load(corrupt.data(), corrupt.size()), ParamError::kCrcMismatch);
  EXPECT_EQ(store.load(good.data(), 500), ParamError::kTruncated);
  EXPECT_EQ(store.active().pi, initial.pi);
  EXPECT_EQ(store.active().flags, 0u);
  EXPECT_EQ(store.refused_count(), 2u);
  EXPECT_EQ(store.last_error(), ParamError::kTruncated);
  ASSERT_EQ(store.load(good.data(), good.size()), ParamError::kOk);
  EXPECT_EQ(store.active().pi, sample_set().pi);
  EXPECT_EQ(store.accepted_count(), 1u);
  // A later bad file keeps the newly accepted set.
  EXPECT_EQ(store.load(corrupt.data(), corrupt.size()), ParamError::kCrcMismatch);
  EXPECT_EQ(store.active().pi, sample_set().pi);
}

TEST(ParamFileHost, LoaderNamesTheFileAndTheReason) {
  const std::string dir = (std::filesystem::temp_directory_path() / "ffdrive_params_test").string();
  std::filesystem::create_directories(dir);
  const std::string good = dir + "/good.ffp";
  std::string err;
  ASSERT_TRUE(sim::save_param_file(good, sample_set(), &err)) << err;
  const params::RobotIdentity id = params::identity_of(robot::nominal());
  params::ParamSet out;
  ASSERT_TRUE(sim::load_param_file(good, id, out, &err)) << err;
  EXPECT_EQ(out.pi, sample_set().pi);

  params::ParamSet kept = out;
  params::ParamError code = ParamError::kOk;
  EXPECT_FALSE(sim::load_param_file(dir + "/missing.ffp", id, kept, &err, &code));
  EXPECT_NE(err.find("missing.ffp"), std::string::npos);
  EXPECT_NE(err.find("cannot open"), std::string::npos);

  // Truncated on disk.
  std::vector<std::uint8_t> b = bytes_of(sample_set());
  {
    std::ofstream f(dir + "/short.ffp", std::ios::binary);
    f.write(reinterpret_cast<const char*>(b.data()), 300);
  }
  EXPECT_FALSE(sim::load_param_file(dir + "/short.ffp", id, kept, &err, &code));
  EXPECT_EQ(code, ParamError::kTruncated);
  EXPECT_NE(err.find("truncated"), std::string::npos) << err;
  // Over-long on disk (a file with a trailer).
  {
    std::ofstream f(dir + "/long.ffp", std::ios::binary);
    f.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
    f.write("extra", 5);
  }
  EXPECT_FALSE(sim::load_param_file(dir + "/long.ffp", id, kept, &err, &code));
  EXPECT_EQ(code, ParamError::kTooLong);
  // Bit-flipped on disk.
  b[300] ^= 0x04;
  {
    std::ofstream f(dir + "/flip.ffp", std::ios::binary);
    f.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
  }
  EXPECT_FALSE(sim::load_param_file(dir + "/flip.ffp", id, kept, &err, &code));
  EXPECT_EQ(code, ParamError::kCrcMismatch);
  EXPECT_NE(err.find("corrupt"), std::string::npos) << err;
  EXPECT_EQ(kept.pi, out.pi);  // untouched by every refusal
  std::filesystem::remove_all(dir);
}

TEST(ParamFileHost, GeneratedHeaderHoldsTheFileBytes) {
  const std::string h = sim::compiled_params_header(sample_set(), "test");
  EXPECT_NE(h.find("kCompiledParamFile[kFileSize]"), std::string::npos);
  const auto b = bytes_of(sample_set());
  // The bytes appear in order as 0xNN literals.
  std::vector<std::uint8_t> parsed;
  for (std::size_t pos = h.find("= {"); (pos = h.find("0x", pos)) != std::string::npos; pos += 4) {
    parsed.push_back(static_cast<std::uint8_t>(std::stoul(h.substr(pos + 2, 2), nullptr, 16)));
  }
  EXPECT_EQ(parsed, b);
}

TEST(ParamFile, CompiledInFileMatchesThisRobot) {
  // The generated header the target build compiles in must still pass every check: a change
  // of the DH table or the gears without regenerating it fails here, not on the arm.
  params::ParamSet out;
  ASSERT_EQ(params::parse_param_file(params::kCompiledParamFile, params::kFileSize,
                                     params::identity_of(robot::nominal()), out),
            ParamError::kOk);
  EXPECT_EQ(out.flags, params::kFlagIdentified);
  EXPECT_GT(out.pi[static_cast<std::size_t>(5 * robot::kParamsPerJoint + robot::kM)], 0.0);
}
