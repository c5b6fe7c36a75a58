// The versioned parameter file (firmware/include/ffdrive/params/param_file.hpp): a valid file
// (format 2: the arm's parameters and the payload as load data) round-trips bit-exactly;
// truncated, over-long, bit-flipped, wrong-version, wrong-robot, non-finite and bad-payload files
// are refused with their own code and message, and the parameters in force stay as they were;
// format-1 files (payload lumped in) are still read; CRC-valid files no arm can have (zero mass,
// indefinite inertia, triangle inequality, negative friction, a far COM, M(q) not positive
// definite) are refused by the plausibility rules, each with its code and a message naming the
// link. Also the host reader (sim/ident_io.hpp) and the generated header.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "ffdrive/params/compiled_params.hpp"
#include "ffdrive/params/param_file.hpp"
#include "ffdrive/robot/ik.hpp"
#include "ffdrive/sim/ident_io.hpp"
#include "ffdrive/sim/planner.hpp"
#include "ffdrive/sim/teach_points.hpp"
#include "fuzz/plausible_oracle.hpp"

using namespace ffdrive;
using params::ParamError;

namespace {

params::ParamSet sample_set() {
  robot::ModelParams m = robot::nominal_model_params(robot::nominal());
  m.arm(1) = -1.25e-3;  // any values, also negative ones (link 1's XY), must survive bit-exactly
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

// --- plausibility -------------------------------------------------------------------------------

namespace {

// Index of parameter k of link (1..6) in StdParams order.
std::size_t at(std::size_t link, int k) {
  return (link - 1) * static_cast<std::size_t>(robot::kParamsPerJoint) +
         static_cast<std::size_t>(k);
}

params::ParamSet nominal_set() {
  return params::ParamSet::from(params::identity_of(robot::nominal()),
                                robot::nominal_model_params(robot::nominal()),
                                params::kFlagIdentified);
}

// Link `link`'s ten inertial parameters from a mass, COM and inertia about the COM.
void set_link(params::ParamSet& s, std::size_t link, double m, const Vec3<double>& c,
              const Mat3<double>& ic) {
  const robot::InertialParams p = robot::inertial_parameters(m, c, ic);
  for (int k = 0; k < robot::kNumInertialParams; ++k)
    s.pi[at(link, k)] = p[static_cast<std::size_t>(k)];
}

struct Refused {
  ParamError code;
  params::ParamDetail why;
  std::string message;
  bool out_untouched = false;  // the output set as it was before the parse
};

Refused load(const params::ParamSet& s) {
  const auto b = bytes_of(s);
  Refused r;
  params::ParamSet out = sample_set();
  r.code = params::parse_param_file(b.data(), b.size(), params::identity_of(robot::nominal()), out,
                                    &r.why);
  r.out_untouched = out.pi == sample_set().pi;
  char text[256];
  params::describe(r.why, text, sizeof text);
  r.message = text;
  return r;
}

double min_mass_matrix_eig(const params::ParamSet& s, const JointVec<double>& q) {
  const auto model = robot::make_rnea_model<double>(robot::nominal(), s.std_params());
  robot::RneaData<double> data;
  return Eigen::SelfAdjointEigenSolver<JointMat<double>>(robot::mass_matrix(model, data, q))
      .eigenvalues()(0);
}

// The impossible files of docs/identification.md §6, each from the nominal arm with one change.
struct Impossible {
  const char* name;
  void (*change)(params::ParamSet&);
  ParamError code;
  unsigned link;
  const char* message;  // a part of the message
  bool oracle = true;   // the oracle agrees (false: at a bound its rounding allowance passes)
};

const Impossible kImpossible[] = {
    {"zero mass", [](params::ParamSet& s) { s.pi[at(3, robot::kM)] = 0.0; }, ParamError::kLinkMass,
     3, "link 3 mass 0 kg (must be > 0)"},
    {"negative mass", [](params::ParamSet& s) { s.pi[at(1, robot::kM)] = -5.0; },
     ParamError::kLinkMass, 1, "link 1 mass -5 kg"},
    // M(q) indefinite by a link inertia: link 1's ZZ about its origin -50 kg m² (min eigenvalue
    // of M(q) about -50 kg m², checked below): the link's own rule refuses it first.
    {"indefinite inertia", [](params::ParamSet& s) { s.pi[at(1, robot::kZZ)] = -50.0; },
     ParamError::kLinkInertia, 1, "link 1 inertia about its centre of mass not positive definite"},
    // Link 5 as a rod along its x axis: no inertia about it (semi-definite, the triangle
    // inequality with equality) — a payload may be that, a link not. Binary-exact numbers, so
    // I_c = I_o - m (|c|² 1 - c cᵀ) comes back with an exact zero.
    {"rod (semi-definite)",
     [](params::ParamSet& s) {
       set_link(s, 5, 0.5, Vec3<double>(0.0, 0.0, 0.25),
                Mat3<double>(Vec3<double>(0.0, 0.00048828125, 0.00048828125).asDiagonal()));
     },
     ParamError::kLinkInertia, 5, "link 5 inertia about its centre of mass not positive definite",
     false},
    // Link 2: Iyy 0.030 > Ixx + Izz = 0.0275 about its COM, still positive definite.
    {"triangle inequality", [](params::ParamSet& s) { s.pi[at(2, robot::kYY)] += 0.006; },
     ParamError::kLinkTriangle, 2, "link 2 principal moments break the triangle inequality"},
    {"negative viscous", [](params::ParamSet& s) { s.pi[at(4, robot::kFV)] = -0.1; },
     ParamError::kFriction, 4, "joint 4 viscous friction FV -0.1 N m s/rad (must be >= 0)"},
    {"negative Coulomb", [](params::ParamSet& s) { s.pi[at(5, robot::kFC)] = -0.01; },
     ParamError::kFriction, 5, "joint 5 Coulomb friction FC -0.01 N m"},
    {"breakaway below zero", [](params::ParamSet& s) { s.pi[at(6, robot::kFS)] = -0.5; },
     ParamError::kFriction, 6, "joint 6 breakaway friction FC + FS -0.1 N m"},
    {"negative rotor inertia", [](params::ParamSet& s) { s.pi[at(2, robot::kIA)] = -0.01; },
     ParamError::kRotorInertia, 2, "joint 2 rotor inertia (armature IA) -0.01 kg m^2"},
    // A first moment of 1e4 kg m on the 3.5 kg upper arm: its COM 2.86 km away.
    {"1e4 first moment", [](params::ParamSet& s) { s.pi[at(2, robot::kMX)] = 1e4; },
     ParamError::kLinkCom, 2, "link 2 centre of mass (first moment / mass) 2.86e+03 m"},
    // A 1.5e-172 kg flange with its COM 17 m out: m² and |m c|² both underflow to zero, and
    // compared as they stand they would pass (the loader compares them scaled).
    {"tiny mass, far COM",
     [](params::ParamSet& s) {
       s.pi[at(6, robot::kM)] = 1.5e-172;
       s.pi[at(6, robot::kMX)] = 17.0 * 1.5e-172;
       s.pi[at(6, robot::kMY)] = 0.0;
       s.pi[at(6, robot::kMZ)] = 0.0;
     },
     ParamError::kLinkCom, 6, "link 6 centre of mass (first moment / mass) 17 m"},
    // Every link physical by itself, but joint 6 moves almost nothing: no armature and a 1 g
    // flange with 1.5e-9 kg m² about its axis (M66 = 1.5e-9 kg m²).
    {"M(q) singular",
     [](params::ParamSet& s) {
       s.payload = robot::no_payload();
       set_link(s, 6, 1e-3, Vec3<double>(0.0, 0.0, 0.01),
                Mat3<double>(Vec3<double>(1e-9, 1e-9, 1.5e-9).asDiagonal()));
       s.pi[at(6, robot::kIA)] = 0.0;
     },
     ParamError::kMassMatrix, 6,
     "M(q) not positive definite at check pose 1 (zero): joint 6 pivot"},
};

}  // namespace

TEST(ParamPlausibility, EveryImpossibleFileIsRefusedWithItsCodeAndMessage) {
  std::set<ParamError> codes;
  for (const Impossible& c : kImpossible) {
    params::ParamSet s = nominal_set();
    c.change(s);
    const Refused r = load(s);
    EXPECT_EQ(r.code, c.code) << c.name << ": " << r.message;
    EXPECT_EQ(r.why.error, c.code) << c.name;
    EXPECT_EQ(r.why.link, c.link) << c.name;
    EXPECT_TRUE(r.out_untouched) << c.name << ": a refusal writes no output";
    EXPECT_NE(r.message.find(c.message), std::string::npos) << c.name << ": " << r.message;
    EXPECT_EQ(r.message.find("parameter file implausible: "), 0u) << r.message;
    // The same set through the plausibility rules alone, and the independent oracle.
    EXPECT_EQ(params::plausibility(s), c.code) << c.name;
    if (c.oracle) {
      EXPECT_EQ(test::oracle_plausibility(s), c.code) << c.name;
    }
    codes.insert(r.code);
    std::printf("%-24s -> %s\n", c.name, r.message.c_str());
  }
  // One code per rule, each its own message.
  EXPECT_EQ(codes.size(), 7u);
  // The indefinite file really makes M(q) indefinite (at the zero pose and at p3).
  params::ParamSet s = nominal_set();
  kImpossible[2].change(s);  // indefinite inertia
  const double eig0 = min_mass_matrix_eig(s, JointVec<double>::Zero());
  JointVec<double> p3;
  for (std::size_t j = 0; j < kNumJoints; ++j)
    p3(static_cast<Eigen::Index>(j)) = params::kCheckPoses_rad[1][j];
  const double eig3 = min_mass_matrix_eig(s, p3);
  std::printf("link 1 ZZ = -50 kg m^2: min eigenvalue of M(q) %.1f kg m^2 (zero pose), %.1f (p3)\n",
              eig0, eig3);
  EXPECT_LT(eig0, -40.0);
  EXPECT_LT(eig3, -40.0);
}

TEST(ParamPlausibility, TheBoundsThemselvesAreAccepted) {
  auto ok = [](void (*change)(params::ParamSet&)) {
    params::ParamSet s = nominal_set();
    change(s);
    return load(s).code;
  };
  // COM exactly 0.5 m from the frame (forearm, along -z4), and just beyond.
  EXPECT_EQ(ok([](params::ParamSet& s) {
              set_link(s, 4, 1.5, Vec3<double>(0.0, 0.0, -0.5),
                       Mat3<double>(Vec3<double>(0.006, 0.0058, 0.0012).asDiagonal()));
            }),
            ParamError::kOk);
  EXPECT_EQ(ok([](params::ParamSet& s) {
              set_link(s, 4, 1.5, Vec3<double>(0.0, 0.0, -0.5001),
                       Mat3<double>(Vec3<double>(0.006, 0.0058, 0.0012).asDiagonal()));
            }),
            ParamError::kLinkCom);
  // Triangle inequality with equality (a thin plate: Izz = Ixx + Iyy) is a body.
  EXPECT_EQ(ok([](params::ParamSet& s) {
              set_link(s, 5, 0.6, Vec3<double>(0.0, -0.01, 0.005),
                       Mat3<double>(Vec3<double>(0.0004, 0.0002, 0.0006).asDiagonal()));
            }),
            ParamError::kOk);
  // No friction at all, no armature, a breakaway excess below zero down to -FC (the committed
  // identification has FS = -1.45 N m on J1 with FC = 2.50 N m).
  EXPECT_EQ(ok([](params::ParamSet& s) {
              for (std::size_t l = 1; l <= kNumJoints; ++l) {
                s.pi[at(l, robot::kFC)] = 0.0;
                s.pi[at(l, robot::kFV)] = 0.0;
                s.pi[at(l, robot::kFS)] = 0.0;
              }
              s.pi[at(3, robot::kIA)] = 0.0;
            }),
            ParamError::kOk);
  EXPECT_EQ(ok([](params::ParamSet& s) { s.pi[at(1, robot::kFS)] = -s.pi[at(1, robot::kFC)]; }),
            ParamError::kOk);
  // A 1 g link is still a link (its COM near, its inertia positive definite).
  EXPECT_EQ(ok([](params::ParamSet& s) {
              set_link(s, 6, 1e-3, Vec3<double>(0.0, 0.0, 0.01),
                       Mat3<double>(Vec3<double>(1e-7, 1e-7, 1.5e-7).asDiagonal()));
            }),
            ParamError::kOk);
}

TEST(ParamStore, ImplausibleFilesLeaveTheParametersInForce) {
  const params::ParamSet initial = nominal_set();
  params::ParamStore store(params::identity_of(robot::nominal()), initial);
  const auto good = bytes_of(sample_set());
  ASSERT_EQ(store.load(good.data(), good.size()), ParamError::kOk);
  std::uint32_t refused = 0;
  for (const Impossible& c : kImpossible) {
    params::ParamSet s = nominal_set();
    c.change(s);
    const auto b = bytes_of(s);
    EXPECT_EQ(store.load(b.data(), b.size()), c.code) << c.name;
    ++refused;
    EXPECT_EQ(store.last_error(), c.code);
    EXPECT_EQ(store.last_detail().link, c.link);
    char text[256];
    store.last_message(text, sizeof text);
    EXPECT_NE(std::string(text).find(c.message), std::string::npos) << text;
    // The set in force is the last accepted one, bit for bit.
    EXPECT_EQ(store.active().pi, sample_set().pi) << c.name;
    EXPECT_EQ(store.active().payload.mass_kg, sample_set().payload.mass_kg);
  }
  EXPECT_EQ(store.refused_count(), refused);
  EXPECT_EQ(store.accepted_count(), 1u);
}

TEST(ParamPlausibility, TheValidFilesAreAccepted) {
  test::OracleFigures f;
  const params::RobotIdentity id = params::identity_of(robot::nominal());
  params::ParamSet out;
  // The compiled-in header (the demo's identification, seed 1, 3 kg).
  ASSERT_EQ(params::parse_param_file(params::kCompiledParamFile, params::kFileSize, id, out),
            ParamError::kOk);
  ASSERT_EQ(test::oracle_plausibility(out, &f), ParamError::kOk);
  std::printf("compiled_params.hpp: min eig M(q) %.4g kg m^2, min principal moment %.3g kg m^2\n",
              f.min_mass_matrix_eig_kgm2, f.min_link_inertia_eig_kgm2);
  EXPECT_GT(f.min_mass_matrix_eig_kgm2, 1e-3);
  // The nominal (CAD) sets: arm + load data, lumped, format 1.
  for (const params::ParamSet& s :
       {nominal_set(), params::ParamSet::from(id, robot::standard_parameters(robot::nominal()), 0u),
        sample_set()}) {
    EXPECT_EQ(parse(bytes_of(s), out), ParamError::kOk);
    EXPECT_EQ(parse(v1_bytes_of(s), out), ParamError::kOk);
    ASSERT_EQ(test::oracle_plausibility(s, &f), ParamError::kOk);
    std::printf("nominal: min eig M(q) %.4g kg m^2, min principal moment %.3g kg m^2\n",
                f.min_mass_matrix_eig_kgm2, f.min_link_inertia_eig_kgm2);
  }
  // The fuzz corpus' valid seeds (the command-line tests run the programs on them).
  const std::string data = sim::default_gate_points_file();  // SOURCE/host_sim/data/...
  const std::string corpus = data.substr(0, data.find_last_of('/')) + "/../../tests/fuzz/corpus/";
  for (const char* name : {"valid", "format_v1", "lumped"}) {
    std::ifstream in(corpus + "param_file/" + name, std::ios::binary);
    ASSERT_TRUE(in) << name;
    const std::vector<std::uint8_t> b((std::istreambuf_iterator<char>(in)),
                                      std::istreambuf_iterator<char>());
    EXPECT_EQ(params::parse_param_file(b.data(), b.size(), id, out), ParamError::kOk) << name;
  }
}

// The fuzz corpus' implausible seeds (fuzz_seed_gen; the command-line tests run the programs on
// zero_mass) are refused with their codes.
TEST(ParamPlausibility, TheCorpusImplausibleSeedsAreRefused) {
  const std::string data = sim::default_gate_points_file();  // SOURCE/host_sim/data/...
  const std::string dir = data.substr(0, data.find_last_of('/')) + "/../../tests/fuzz/corpus/";
  const std::pair<const char*, ParamError> seeds[] = {
      {"zero_mass", ParamError::kLinkMass},    {"indefinite_inertia", ParamError::kLinkInertia},
      {"triangle", ParamError::kLinkTriangle}, {"negative_viscous", ParamError::kFriction},
      {"far_com", ParamError::kLinkCom},       {"tiny_far_com", ParamError::kLinkCom}};
  for (const auto& [name, code] : seeds) {
    std::ifstream in(dir + "param_file/" + name, std::ios::binary);
    ASSERT_TRUE(in) << name;
    const std::vector<std::uint8_t> b((std::istreambuf_iterator<char>(in)),
                                      std::istreambuf_iterator<char>());
    params::ParamSet out;
    EXPECT_EQ(
        params::parse_param_file(b.data(), b.size(), params::identity_of(robot::nominal()), out),
        code)
        << name;
  }
}

// The check poses are the zero pose and the teach points of host_sim/data/gate_points.csv as
// the gate path's IK solves them (ik_nearest chained from the planner's seed, p3 p7 p8 p5).
TEST(ParamPlausibility, CheckPosesAreTheTeachPointsInJointSpace) {
  sim::TeachPoints points;
  ASSERT_TRUE(sim::load_teach_points(sim::default_gate_points_file(), points).ok());
  JointVec<double> q_near = sim::PlanOptions{}.q_seed_rad;
  for (std::size_t j = 0; j < kNumJoints; ++j)
    EXPECT_EQ(params::kCheckPoses_rad[0][j], 0.0);
  EXPECT_STREQ(params::kCheckPoseNames[0], "zero");
  std::size_t k = 1;
  for (const std::string& name : sim::default_gate_path()) {
    ASSERT_LT(k, params::kNumCheckPoses);
    EXPECT_EQ(name, params::kCheckPoseNames[k]);
    JointVec<double> q;
    ASSERT_EQ(
        robot::ik_nearest(robot::nominal(), sim::teach_point_pose(*points.find(name)), q_near, q),
        robot::IkStatus::kOk);
    for (std::size_t j = 0; j < kNumJoints; ++j)
      EXPECT_NEAR(params::kCheckPoses_rad[k][j], q(static_cast<Eigen::Index>(j)), 1e-4)
          << name << " J" << j + 1;
    q_near = q;
    ++k;
  }
  EXPECT_EQ(k, params::kNumCheckPoses);
}

// Random sets near the nominal arm (each value scaled by a factor in [-1, 3]: about half of them
// implausible): the loader and the independent oracle agree on every one, code for code.
TEST(ParamPlausibility, LoaderAndOracleAgreeOnRandomSets) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> factor(-1.0, 3.0);
  std::uniform_int_distribution<std::size_t> field(0, params::kNumParams - 1);
  int accepted = 0, refused = 0;
  for (int k = 0; k < 20000; ++k) {
    params::ParamSet s = nominal_set();
    const int changes = 1 + static_cast<int>(rng() % 3);
    for (int c = 0; c < changes; ++c)
      s.pi[field(rng)] *= factor(rng);
    const ParamError e = params::plausibility(s);
    ASSERT_EQ(e, test::oracle_plausibility(s)) << k;
    (e == ParamError::kOk ? accepted : refused)++;
  }
  std::printf("random sets: %d accepted, %d refused\n", accepted, refused);
  EXPECT_GT(accepted, 1000);
  EXPECT_GT(refused, 1000);
}
