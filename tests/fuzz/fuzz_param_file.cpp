// libFuzzer harness: the parameter-file loader (params/param_file.hpp).
// Each input is parsed twice: as given (almost always stopped by size, magic or CRC), and with
// its CRC-32 patched to match (so the checks behind the CRC — layout, identity, flags, values —
// see mutated contents too). Invariants:
//   - a file that parses re-serialises to the very same 720 bytes, and every parameter is finite;
//   - a refused file leaves the output untouched and ParamStore keeps the old parameters;
//   - the answer is one of the documented codes, each with a message.
#include <array>
#include <cstring>
#include <vector>

#include "ffdrive/params/param_file.hpp"
#include "fuzz_common.hpp"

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
  return s;
}

bool same_set(const params::ParamSet& a, const params::ParamSet& b) {
  return a.identity.name == b.identity.name && a.identity.fingerprint == b.identity.fingerprint &&
         a.flags == b.flags &&
         std::memcmp(a.pi.data(), b.pi.data(), sizeof(double) * params::kNumParams) == 0;
}

void check_one(const std::uint8_t* data, std::size_t size) {
  const params::ParamSet before = sentinel_set();
  params::ParamSet out = before;
  const params::ParamError e = params::parse_param_file(data, size, expected(), out);
  FUZZ_CHECK(static_cast<int>(e) <= static_cast<int>(params::ParamError::kNullBuffer));
  FUZZ_CHECK(std::strlen(params::to_string(e)) > 0);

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
  FUZZ_CHECK(size == params::kFileSize);
  for (double v : out.pi)
    FUZZ_CHECK(std::isfinite(v));
  FUZZ_CHECK(out.identity.name == expected().name);
  FUZZ_CHECK(out.identity.fingerprint == expected().fingerprint);
  FUZZ_CHECK((out.flags & ~params::kFlagIdentified) == 0u);
  FUZZ_CHECK(same_set(store.active(), out));
  FUZZ_CHECK(store.accepted_count() == 1u);
  // Re-serialises to the same bytes.
  std::array<std::uint8_t, params::kFileSize> again{};
  FUZZ_CHECK(params::write_param_file(out, again.data(), again.size()) == params::kFileSize);
  FUZZ_CHECK(std::memcmp(again.data(), data, params::kFileSize) == 0);
  // The standard parameters it yields are finite too.
  const robot::StdParams p = out.std_params();
  FUZZ_CHECK(fuzz::all_finite(p));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  check_one(size == 0 ? nullptr : data, size);
  if (size >= params::kCrcOffset + 4) {
    std::vector<std::uint8_t> fixed(data, data + size);
    const std::uint32_t crc = params::crc32(fixed.data(), params::kCrcOffset);
    for (std::size_t k = 0; k < 4; ++k)
      fixed[params::kCrcOffset + k] = static_cast<std::uint8_t>((crc >> (8 * k)) & 0xFFu);
    check_one(fixed.data(), fixed.size());
  }
  return 0;
}
