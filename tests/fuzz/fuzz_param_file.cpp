// libFuzzer harness: the parameter-file loader (params/param_file.hpp), formats 2 and 1.
// Each input is parsed twice: as given (almost always stopped by size, magic or CRC), and with
// its CRC-32 patched to match (at the offset of the format its byte 4 names, so the checks
// behind the CRC — layout, identity, flags, values, payload — see mutated contents too).
// Invariants:
//   - a file that parses is 800 bytes of format 2 or 720 of format 1, every parameter and
//     payload number is finite, the payload passes robot::validate_payload, and a lumped set
//     (every format-1 file) carries no payload;
//   - it re-serialises to the very same bytes in its own format (write_param_file for format 2,
//     write_param_file_v1 for format 1), and a format-1 set written as format 2 reads back the
//     same set;
//   - a file that parses is plausible: every link's mass > 0, COM within 0.5 m, inertia about
//     the COM positive definite with the triangle inequalities, rotor inertia >= 0, friction
//     dissipative, M(q) positive definite on the check poses — judged by an independent oracle
//     (plausible_oracle.hpp: Eigen's eigen solver, not the loader's minors and LDLᵀ);
//   - a refused file leaves the output untouched and ParamStore keeps the old parameters;
//   - the answer is one of the documented codes, each with a message; a plausibility refusal
//     names its link or joint (1..6) and, for M(q), its check pose.
#include <array>
#include <cstring>
#include <vector>

#include "ffdrive/params/param_file.hpp"
#include "fuzz_common.hpp"
#include "plausible_oracle.hpp"

using namespace ffdrive;

namespace {

const params::RobotIdentity& expected() {
  static const params::RobotIdentity id = params::identity_of(robot::nominal());
  return id;
}

params::ParamSet sentinel_set() {
  params::ParamSet s;
  s.identity = expected();
  s.flags = params::kFlagIdentified;
  for (std::size_t i = 0; i < params::kNumParams; ++i)
    s.pi[i] = 0.5 + static_cast<double>(i);
  s.payload = robot::payload_of(robot::nominal());
  return s;
}

bool same_payload(const robot::Payload& a, const robot::Payload& b) {
  return std::memcmp(&a.mass_kg, &b.mass_kg, sizeof(double)) == 0 &&
         std::memcmp(a.com_m.data(), b.com_m.data(), 3 * sizeof(double)) == 0 &&
         std::memcmp(a.inertia_com_kgm2.data(), b.inertia_com_kgm2.data(), 9 * sizeof(double)) == 0;
}

bool same_set(const params::ParamSet& a, const params::ParamSet& b) {
  return a.identity.name == b.identity.name && a.identity.fingerprint == b.identity.fingerprint &&
         a.flags == b.flags && a.payload_lumped == b.payload_lumped &&
         same_payload(a.payload, b.payload) &&
         std::memcmp(a.pi.data(), b.pi.data(), sizeof(double) * params::kNumParams) == 0;
}

void check_one(const std::uint8_t* data, std::size_t size) {
  const params::ParamSet before = sentinel_set();
  params::ParamSet out = before;
  params::ParamDetail why;
  const params::ParamError e = params::parse_param_file(data, size, expected(), out, &why);
  FUZZ_CHECK(static_cast<int>(e) <= static_cast<int>(params::kLastParamError));
  FUZZ_CHECK(std::strlen(params::to_string(e)) > 0);
  FUZZ_CHECK(why.error == e);
  char text[256];
  FUZZ_CHECK(params::describe(why, text, sizeof text) > 0 && std::strlen(text) < sizeof text);
  if (static_cast<int>(e) >= static_cast<int>(params::ParamError::kLinkMass)) {
    FUZZ_CHECK(why.link >= 1u && why.link <= kNumJoints);
    FUZZ_CHECK(e != params::ParamError::kMassMatrix ||
               (why.pose >= 1u && why.pose <= params::kNumCheckPoses));
  }

  params::ParamStore store(expected(), before);
  const params::ParamError es = store.load(data, size);
  FUZZ_CHECK(es == e);
  FUZZ_CHECK(store.last_error() == e);
  if (e != params::ParamError::kOk) {
    FUZZ_CHECK(same_set(out, before));             // refused: output untouched
    FUZZ_CHECK(same_set(store.active(), before));  // old parameters kept
    FUZZ_CHECK(store.refused_count() == 1u && store.accepted_count() == 0u);
    return;
  }
  const bool v1 = data[4] == params::kFormatVersionV1;
  FUZZ_CHECK(size == (v1 ? params::kFileSizeV1 : params::kFileSize));
  for (double v : out.pi)
    FUZZ_CHECK(std::isfinite(v));
  FUZZ_CHECK(robot::validate_payload(out.payload) == robot::PayloadError::kOk);
  FUZZ_CHECK(test::oracle_plausibility(out) == params::ParamError::kOk);
  FUZZ_CHECK(!v1 || out.payload_lumped);
  FUZZ_CHECK(!out.payload_lumped || same_payload(out.payload, robot::no_payload()));
  FUZZ_CHECK(out.identity.name == expected().name);
  FUZZ_CHECK(out.identity.fingerprint == expected().fingerprint);
  FUZZ_CHECK((out.flags & ~params::kFlagIdentified) == 0u);
  FUZZ_CHECK(same_set(store.active(), out));
  FUZZ_CHECK(store.accepted_count() == 1u);
  // Re-serialises to the same bytes in its own format.
  std::array<std::uint8_t, params::kFileSize> again{};
  const std::size_t n = v1 ? params::write_param_file_v1(out, again.data(), again.size())
                           : params::write_param_file(out, again.data(), again.size());
  FUZZ_CHECK(n == size);
  FUZZ_CHECK(std::memcmp(again.data(), data, size) == 0);
  if (v1) {
    // Converted to format 2 it reads back as the same set.
    FUZZ_CHECK(params::write_param_file(out, again.data(), again.size()) == params::kFileSize);
    params::ParamSet converted;
    FUZZ_CHECK(params::parse_param_file(again.data(), params::kFileSize, expected(), converted) ==
               params::ParamError::kOk);
    FUZZ_CHECK(same_set(converted, out));
  }
  // The whole model it yields is finite too.
  const robot::StdParams p = out.std_params();
  FUZZ_CHECK(fuzz::all_finite(p));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  check_one(size == 0 ? nullptr : data, size);
  const bool v1 = size > 4 && data[4] == params::kFormatVersionV1;
  const std::size_t crc_at = v1 ? params::kCrcOffsetV1 : params::kCrcOffset;
  if (size >= crc_at + 4) {
    std::vector<std::uint8_t> fixed(data, data + size);
    const std::uint32_t crc = params::crc32(fixed.data(), crc_at);
    for (std::size_t k = 0; k < 4; ++k)
      fixed[crc_at + k] = static_cast<std::uint8_t>((crc >> (8 * k)) & 0xFFu);
    check_one(fixed.data(), fixed.size());
  }
  return 0;
}
