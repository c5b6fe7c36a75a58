// The versioned parameter file (firmware/include/ffdrive/params/param_file.hpp): a valid file
// (format 2: the arm's parameters and the payload as load data) round-trips bit-exactly;
// truncated, over-long, bit-flipped, wrong-version, wrong-robot, non-finite and bad-payload files
// are refused with their own code and message, and the parameters in force stay as they were;
// format-1 files (payload lumped in) are still read. Also the host reader (sim/ident_io.hpp)
// and the generated header.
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
  robot::ModelParams m = robot::nominal_model_params(robot::nominal());
  m.arm(3) = -1.25e-3;  // any values, also negative ones, must survive bit-exactly
  m.payload.inertia_com_kgm2(0, 1) = m.payload.inertia_com_kgm2(1, 0) = 1.0e-4;
  m.payload.com_m.x() = -0.0123;
  return params::ParamSet::from(params::identity_of(robot::nominal()), m, params::kFlagIdentified);
}

std::vector<std::uint8_t> v1_bytes_of(const params::ParamSet& s) {
  std::vector<std::uint8_t> b(params::kFileSizeV1);
  EXPECT_EQ(params::write_param_file_v1(s, b.data(), b.size()), params::kFileSizeV1);
  return b;
}

bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof a) == 0;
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
  EXPECT_FALSE(out.payload_lumped);
  EXPECT_TRUE(same_bits(out.payload.mass_kg, in.payload.mass_kg));
  for (int r = 0; r < 3; ++r) {
    EXPECT_TRUE(same_bits(out.payload.com_m(r), in.payload.com_m(r)));
    for (int c = 0; c < 3; ++c)
      EXPECT_TRUE(same_bits(out.payload.inertia_com_kgm2(r, c), in.payload.inertia_com_kgm2(r, c)));
  }
  EXPECT_EQ(b.size(), 800u);
  EXPECT_EQ(b[4], 2);  // format 2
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
  EXPECT_EQ(params::parse_param_file(nullptr, 800, params::identity_of(robot::nominal()), out),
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
    b[4] = 3;  // format version 3, CRC recomputed: a well-formed file of an unknown format
    refresh_crc(b);
    EXPECT_EQ(parse(b, out), ParamError::kUnsupportedFormat);
  }
  {
    auto b = bytes_of(sample_set());
    b[6] = 1;  // format 2 with layout 1: the layout belongs to format 1
    refresh_crc(b);
    EXPECT_EQ(parse(b, out), ParamError::kLayoutMismatch);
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

TEST(ParamFile, BadLoadDataIsRefused) {
  params::ParamSet out;
  const params::ParamSet good = sample_set();
  auto refused = [&](auto change) {
    params::ParamSet s = good;
    change(s);
    return parse(bytes_of(s), out);
  };
  EXPECT_EQ(refused([](params::ParamSet& s) { s.payload.mass_kg = 10.5; }),
            ParamError::kBadPayload);
  EXPECT_EQ(refused([](params::ParamSet& s) { s.payload.com_m.z() = 0.4; }),
            ParamError::kBadPayload);
  EXPECT_EQ(refused([](params::ParamSet& s) { s.payload.inertia_com_kgm2(2, 2) = 0.01; }),
            ParamError::kBadPayload);  // Izz > Ixx + Iyy
  EXPECT_EQ(refused([](params::ParamSet& s) {
              s.payload.mass_kg = 0.0;  // inertia without mass
            }),
            ParamError::kBadPayload);
  EXPECT_EQ(refused([](params::ParamSet& s) {
              s.payload.inertia_com_kgm2(0, 0) = std::numeric_limits<double>::quiet_NaN();
            }),
            ParamError::kNonFinite);
  {
    // Flagged lumped but carrying a payload: ambiguous, refused.
    auto b = bytes_of(good);
    b[40] |= static_cast<std::uint8_t>(params::kFlagPayloadLumped);
    refresh_crc(b);
    EXPECT_EQ(parse(b, out), ParamError::kBadPayload);
  }
  // No payload at all is fine; so is a lumped whole model (its flag, an all-zero block).
  EXPECT_EQ(refused([](params::ParamSet& s) { s.payload = robot::no_payload(); }), ParamError::kOk);
  EXPECT_FALSE(out.payload_lumped);
  const params::ParamSet lumped = params::ParamSet::from(
      params::identity_of(robot::nominal()), robot::standard_parameters(robot::nominal()), 0u);
  ASSERT_EQ(parse(bytes_of(lumped), out), ParamError::kOk);
  EXPECT_TRUE(out.payload_lumped);
  EXPECT_EQ(out.payload.mass_kg, 0.0);
  EXPECT_EQ(out.flags, 0u);
  EXPECT_EQ(out.std_params(), robot::standard_parameters(robot::nominal()));
}

// Format 1 (720 bytes, payload lumped into link 6) is still read: its parameters as they are,
// no load data. Every check still applies to it.
TEST(ParamFile, ReadsFormat1WithThePayloadLumpedIn) {
  const params::ParamSet in = sample_set();
  const auto b = v1_bytes_of(in);
  EXPECT_EQ(b[4], 1);
  params::ParamSet out;
  ASSERT_EQ(parse(b, out), ParamError::kOk);
  EXPECT_TRUE(out.payload_lumped);
  EXPECT_EQ(out.payload.mass_kg, 0.0);
  EXPECT_EQ(out.flags, params::kFlagIdentified);
  // The whole model is what format 1 carried: the arm with the payload lumped in.
  EXPECT_EQ(out.std_params(), in.std_params());
  EXPECT_LT(
      (out.std_params() - robot::with_payload(in.arm_params(), in.payload)).cwiseAbs().maxCoeff(),
      1e-15);
  for (std::size_t n = 0; n < params::kFileSizeV1; n += 7)
    EXPECT_EQ(params::parse_param_file(b.data(), n, params::identity_of(robot::nominal()), out),
              ParamError::kTruncated)
        << n;
  std::vector<std::uint8_t> longer = b;
  longer.push_back(0);
  EXPECT_EQ(parse(longer, out), ParamError::kTooLong);
  int refused = 0;
  for (std::size_t byte = 0; byte < params::kFileSizeV1; ++byte) {
    std::vector<std::uint8_t> f = b;
    f[byte] = static_cast<std::uint8_t>(f[byte] ^ (1u << (byte % 8)));
    refused += parse(f, out) != ParamError::kOk;
  }
  EXPECT_EQ(refused, static_cast<int>(params::kFileSizeV1));
  {
    auto f = b;
    f[40] |= static_cast<std::uint8_t>(params::kFlagPayloadLumped);  // not a format-1 flag
    const std::uint32_t c = params::crc32(f.data(), params::kCrcOffsetV1);
    for (int k = 0; k < 4; ++k)
      f[params::kCrcOffsetV1 + static_cast<std::size_t>(k)] =
          static_cast<std::uint8_t>(c >> (8 * k));
    EXPECT_EQ(parse(f, out), ParamError::kBadFlags);
  }
  // Written again, it becomes a format-2 file flagged lumped, and reads back the same.
  params::ParamSet again;
  ASSERT_EQ(parse(bytes_of(out), again), ParamError::kOk);
  EXPECT_TRUE(again.payload_lumped);
  EXPECT_EQ(again.pi, out.pi);
}

TEST(ParamFile, EveryCodeHasItsOwnMessage) {
  std::set<std::string> seen;
  for (int c = 0; c <= static_cast<int>(params::kLastParamError); ++c) {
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
  // Format 2: the arm alone, the demo's 3 kg beside it as load data.
  EXPECT_FALSE(out.payload_lumped);
  EXPECT_EQ(out.payload.mass_kg, 3.0);
  EXPECT_LT(out.pi[static_cast<std::size_t>(5 * robot::kParamsPerJoint + robot::kM)], 1.0);
}
