#pragma once
// The versioned dynamic-parameter file the firmware loads (docs/identification.md §6): parsed and
// validated from a byte buffer, no heap, no exceptions. The host reads the file into a buffer
// (sim/ident_io.hpp); the target build compiles the same bytes in through a generated header
// (params/compiled_params.hpp) and validates them at boot with this very parser.
//
// Format 2 (written; little-endian, kFileSize = 800 bytes, fixed): the ARM's parameters without
// the payload, and the payload as load data beside them (robot/payload.hpp).
//   off  size  field
//     0     4  magic "FFDP"
//     4     2  format_version        (kFormatVersion = 2; the byte layout of this table)
//     6     2  layout_version        (kLayoutVersion = 2; meaning and order of the values)
//     8     2  num_joints            (6)
//    10     2  params_per_joint      (14, robot::kParamsPerJoint)
//    12    24  robot_name            ASCII, NUL padded, e.g. "ffdrive-6r-500"
//    36     4  robot_fingerprint     CRC-32 of the description's kinematics and drives
//    40     4  flags                 bit 0: identified (else nominal/CAD); bit 1: payload lumped
//                                    into the arm parameters (no load data; payload block 0)
//    44   672  arm params            84 IEEE-754 binary64, robot::StdParams order, link 6
//                                    WITHOUT the payload
//   716    80  payload               10 binary64: mass_kg, com_m x y z (link-6 frame, from the
//                                    flange), inertia about the COM Ixx Iyy Izz Ixy Ixz Iyz
//                                    [kg m^2]
//   796     4  crc32                 CRC-32 (IEEE 802.3, reflected 0xEDB88320) of bytes 0..795
//
// Format 1 (still read, never written; 720 bytes): the same header with format and layout 1,
// the 84 parameters at 44 with the payload LUMPED into link 6, the CRC at 716. Read as
// payload_lumped: the parameters as they are, no load data (payload none), so a controller
// built from it cannot be told another payload (docs/identification.md §6).
//
// API
//   std::uint32_t crc32(const std::uint8_t* data, std::size_t size)
//   std::uint32_t robot_fingerprint(const robot::Description&)
//   RobotIdentity identity_of(const robot::Description&)  name kRobotName + fingerprint
//   ParamError parse_param_file(data, size, expected_identity, ParamSet& out)
//       format 1 or 2; out is written only when the result is kOk
//   std::size_t write_param_file(const ParamSet&, std::uint8_t* buf, std::size_t capacity)
//       format 2 (kFileSize bytes)
//   std::size_t write_param_file_v1(const ParamSet&, buf, capacity)   format 1, payload lumped
//       in (what firmware before format 2 reads; tools and tests)
//   const char* to_string(ParamError)                       one clear sentence per code
//   class ParamStore: the parameters in force; load() replaces them only with a valid file

#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/payload.hpp"
#include "ffdrive/robot/rnea.hpp"

namespace ffdrive::params {

inline constexpr std::uint8_t kMagic[4] = {'F', 'F', 'D', 'P'};
inline constexpr std::uint16_t kFormatVersion = 2;
// Layout 2: robot::StdParams of the arm, 14 per joint (XX XY XZ YY YZ ZZ MX MY MZ M IA FC FV
// FS), then the payload's 10 numbers. Layout 1: the same 84 with the payload lumped in.
inline constexpr std::uint16_t kLayoutVersion = 2;
inline constexpr std::uint16_t kFormatVersionV1 = 1;
inline constexpr std::uint16_t kLayoutVersionV1 = 1;
inline constexpr std::size_t kRobotNameSize = 24;
inline constexpr std::size_t kNumParams = static_cast<std::size_t>(robot::kNumStdParams);
inline constexpr std::size_t kNumPayloadValues = 10;  // mass, com 3, inertia 6 unique
inline constexpr std::size_t kParamsOffset = 44;
inline constexpr std::size_t kPayloadOffset = kParamsOffset + 8 * kNumParams;      // 716
inline constexpr std::size_t kCrcOffset = kPayloadOffset + 8 * kNumPayloadValues;  // 796
inline constexpr std::size_t kFileSize = kCrcOffset + 4;                           // 800
inline constexpr std::size_t kCrcOffsetV1 = kPayloadOffset;                        // 716
inline constexpr std::size_t kFileSizeV1 = kCrcOffsetV1 + 4;                       // 720
inline constexpr std::uint32_t kFlagIdentified = 1u;
inline constexpr std::uint32_t kFlagPayloadLumped = 2u;  // format 2 only; see ParamSet
// The one arm this firmware is built for (robot/description.hpp).
inline constexpr char kRobotName[] = "ffdrive-6r-500";
static_assert(sizeof(kRobotName) <= kRobotNameSize, "robot name must fit its field");

// Largest magnitude of any standard parameter, SI (kg, kg·m, kg·m², N·m, N·m·s/rad): the whole
// 500 mm arm weighs about 15 kg, so 1e4 leaves four orders of margin while refusing the huge
// values that would saturate every torque or turn Inf·0 into NaN inside the RNEA.
inline constexpr double kMaxParamMagnitude = 1e4;

enum class ParamError : std::uint8_t {
  kOk = 0,
  kTruncated,            // fewer bytes than the format needs
  kTooLong,              // more bytes than the format has
  kBadMagic,             // not a parameter file
  kUnsupportedFormat,    // a format version this firmware cannot read
  kCrcMismatch,          // corrupted in storage or transfer
  kLayoutMismatch,       // parameters of another layout version or joint/parameter count
  kRobotNameMismatch,    // written for another robot model
  kFingerprintMismatch,  // written for another kinematics/drive set (other DH or gears)
  kBadName,              // robot name not NUL-terminated ASCII
  kNonFinite,            // a NaN or infinite parameter
  kOutOfRange,           // a magnitude no arm of this class has, or a negative mass/armature
  kBadFlags,             // reserved flag bits set
  kNullBuffer,           // no data given
  kBadPayload,           // load data breaks a payload rule, or is set although flagged lumped
};
inline constexpr ParamError kLastParamError = ParamError::kBadPayload;

inline const char* to_string(ParamError e) {
  switch (e) {
    case ParamError::kOk:
      return "ok";
    case ParamError::kTruncated:
      return "parameter file truncated: shorter than its format's size (800 bytes of format 2, "
             "720 of format 1)";
    case ParamError::kTooLong:
      return "parameter file too long: more than its format's size (800 bytes of format 2, "
             "720 of format 1)";
    case ParamError::kBadMagic:
      return "not an ffdrive parameter file (magic is not FFDP)";
    case ParamError::kUnsupportedFormat:
      return "parameter file format version not supported by this firmware";
    case ParamError::kCrcMismatch:
      return "parameter file corrupt: CRC-32 does not match its contents";
    case ParamError::kLayoutMismatch:
      return "parameter layout version or joint/parameter count differs from this firmware's";
    case ParamError::kRobotNameMismatch:
      return "parameter file is for another robot model (robot name differs)";
    case ParamError::kFingerprintMismatch:
      return "parameter file is for another kinematics/drive set (robot fingerprint differs)";
    case ParamError::kBadName:
      return "robot name field is not NUL-terminated printable ASCII";
    case ParamError::kNonFinite:
      return "parameter file holds a NaN or infinite parameter";
    case ParamError::kOutOfRange:
      return "parameter file holds a value out of range (|value| > 1e4 SI, or a negative mass "
             "or armature)";
    case ParamError::kBadFlags:
      return "parameter file sets reserved flag bits";
    case ParamError::kNullBuffer:
      return "no parameter data";
    case ParamError::kBadPayload:
      return "parameter file payload (load data) invalid: mass 0..10 kg, COM within 0.3 m of "
             "the flange, inertia symmetric positive semi-definite with the triangle "
             "inequalities, none without mass, and all zero when the payload is lumped in";
  }
  return "unknown parameter error";
}

// --- CRC-32 (IEEE 802.3, reflected, init and final xor 0xFFFFFFFF; "123456789" -> 0xCBF43926) --

namespace detail {

// Bitwise table built at compile time: 1 KiB of flash, no run-time init.
inline constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> t{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) {
      c = (c & 1u) != 0u ? 0xEDB88320u ^ (c >> 1) : c >> 1;
    }
    t[i] = c;
  }
  return t;
}
inline constexpr std::array<std::uint32_t, 256> kCrcTable = make_crc_table();

inline std::uint32_t crc32_update(std::uint32_t crc, const std::uint8_t* data, std::size_t size) {
  for (std::size_t i = 0; i < size; ++i) {
    crc = kCrcTable[(crc ^ data[i]) & 0xFFu] ^ (crc >> 8);
  }
  return crc;
}

inline std::uint16_t get_u16(const std::uint8_t* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
inline std::uint32_t get_u32(const std::uint8_t* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
inline std::uint64_t get_u64(const std::uint8_t* p) {
  return static_cast<std::uint64_t>(get_u32(p)) |
         (static_cast<std::uint64_t>(get_u32(p + 4)) << 32);
}
inline void put_u16(std::uint8_t* p, std::uint16_t v) {
  p[0] = static_cast<std::uint8_t>(v & 0xFFu);
  p[1] = static_cast<std::uint8_t>(v >> 8);
}
inline void put_u32(std::uint8_t* p, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) {
    p[k] = static_cast<std::uint8_t>((v >> (8 * k)) & 0xFFu);
  }
}
inline void put_u64(std::uint8_t* p, std::uint64_t v) {
  put_u32(p, static_cast<std::uint32_t>(v & 0xFFFFFFFFu));
  put_u32(p + 4, static_cast<std::uint32_t>(v >> 32));
}
// Finite test on the bit pattern (no <cmath>, no FPU needed): exponent all ones is NaN or Inf.
inline bool finite_bits(std::uint64_t bits) {
  return ((bits >> 52) & 0x7FFu) != 0x7FFu;
}
inline std::uint32_t crc_double(std::uint32_t crc, double v) {
  std::uint8_t b[8];
  put_u64(b, std::bit_cast<std::uint64_t>(v));
  return crc32_update(crc, b, 8);
}

}  // namespace detail

inline std::uint32_t crc32(const std::uint8_t* data, std::size_t size) {
  return detail::crc32_update(0xFFFFFFFFu, data, size) ^ 0xFFFFFFFFu;
}

// --- robot identity -----------------------------------------------------------------------------

struct RobotIdentity {
  std::array<char, kRobotNameSize> name{};
  std::uint32_t fingerprint = 0;
};

// CRC-32 over what the standard parameters' meaning depends on: the DH table (frames the
// inertias are expressed in) and each drive's gear ratio, encoder resolution and friction shape
// velocities. Masses, inertias and friction values are NOT in it: those are what a file changes.
inline std::uint32_t robot_fingerprint(const robot::Description& d) {
  std::uint32_t crc = 0xFFFFFFFFu;
  for (const robot::DhRow& r : d.dh) {
    crc = detail::crc_double(crc, r.a_m);
    crc = detail::crc_double(crc, r.alpha_rad);
    crc = detail::crc_double(crc, r.d_m);
    crc = detail::crc_double(crc, r.offset_rad);
  }
  for (const robot::Drive& dr : d.drives) {
    crc = detail::crc_double(crc, dr.gear_ratio);
    crc = detail::crc_double(crc, static_cast<double>(dr.encoder_counts_per_rev));
    crc = detail::crc_double(crc, dr.stribeck_velocity_rad_s);
    crc = detail::crc_double(crc, dr.sign_smoothing_rad_s);
  }
  return crc ^ 0xFFFFFFFFu;
}

inline RobotIdentity identity_of(const robot::Description& d) {
  RobotIdentity id;
  for (std::size_t i = 0; i + 1 < sizeof(kRobotName); ++i) {
    id.name[i] = kRobotName[i];
  }
  id.fingerprint = robot_fingerprint(d);
  return id;
}

// --- the parameter set --------------------------------------------------------------------------

struct ParamSet {
  RobotIdentity identity;
  std::uint32_t flags = 0;              // kFlagIdentified; the lumped bit is payload_lumped
  std::array<double, kNumParams> pi{};  // the ARM's parameters, robot::StdParams order
  robot::Payload payload;               // load data on link 6 (none when payload_lumped)
  // pi already contains a payload (a format-1 file, or a whole model given to from()): there
  // is no load data; the model is pi as it is.
  bool payload_lumped = false;

  robot::StdParams arm_params() const {
    robot::StdParams p;
    for (std::size_t i = 0; i < kNumParams; ++i) {
      p(static_cast<Eigen::Index>(i)) = pi[i];
    }
    return p;
  }
  // The whole model the controller runs: the arm plus the payload on link 6 (pi as it is when
  // the payload is lumped in).
  robot::StdParams std_params() const {
    return payload_lumped ? arm_params() : robot::with_payload(arm_params(), payload);
  }
  robot::ModelParams model_params() const {
    return robot::ModelParams{arm_params(), payload, payload_lumped};
  }
  // A whole model with its payload lumped in (no load data).
  static ParamSet from(const RobotIdentity& id, const robot::StdParams& p, std::uint32_t flags) {
    ParamSet s;
    s.identity = id;
    s.flags = flags;
    for (std::size_t i = 0; i < kNumParams; ++i) {
      s.pi[i] = p(static_cast<Eigen::Index>(i));
    }
    s.payload_lumped = true;
    return s;
  }
  // The arm and its payload as load data.
  static ParamSet from(const RobotIdentity& id, const robot::ModelParams& m, std::uint32_t flags) {
    ParamSet s = from(id, m.arm, flags);
    s.payload_lumped = m.payload_lumped;
    s.payload = m.payload_lumped ? robot::no_payload() : m.payload;
    return s;
  }
};

namespace detail {

// The payload block's 10 numbers, in file order.
inline void payload_values(const robot::Payload& p, double (&v)[kNumPayloadValues]) {
  const Mat3<double>& i = p.inertia_com_kgm2;
  const double values[kNumPayloadValues] = {p.mass_kg, p.com_m.x(), p.com_m.y(), p.com_m.z(),
                                            i(0, 0),   i(1, 1),     i(2, 2),     i(0, 1),
                                            i(0, 2),   i(1, 2)};
  for (std::size_t k = 0; k < kNumPayloadValues; ++k) {
    v[k] = values[k];
  }
}

inline robot::Payload payload_from_values(const double (&v)[kNumPayloadValues]) {
  robot::Payload p;
  p.mass_kg = v[0];
  p.com_m = Vec3<double>(v[1], v[2], v[3]);
  p.inertia_com_kgm2 << v[4], v[7], v[8], v[7], v[5], v[9], v[8], v[9], v[6];
  return p;
}

}  // namespace detail

// Checks run in this order, so each fault gets the most specific code: size, magic, format
// version, size of that format, CRC (anything after it is known to be what was written),
// layout, identity, flags, values, payload.
inline ParamError parse_param_file(const std::uint8_t* data, std::size_t size,
                                   const RobotIdentity& expected, ParamSet& out) {
  if (data == nullptr) {
    return ParamError::kNullBuffer;
  }
  if (size < 6) {
    return ParamError::kTruncated;
  }
  for (std::size_t i = 0; i < 4; ++i) {
    if (data[i] != kMagic[i]) {
      return ParamError::kBadMagic;
    }
  }
  const std::uint16_t format = detail::get_u16(data + 4);
  if (format != kFormatVersion && format != kFormatVersionV1) {
    return ParamError::kUnsupportedFormat;
  }
  const bool v1 = format == kFormatVersionV1;
  const std::size_t file_size = v1 ? kFileSizeV1 : kFileSize;
  const std::size_t crc_offset = v1 ? kCrcOffsetV1 : kCrcOffset;
  if (size < file_size) {
    return ParamError::kTruncated;
  }
  if (size > file_size) {
    return ParamError::kTooLong;
  }
  if (crc32(data, crc_offset) != detail::get_u32(data + crc_offset)) {
    return ParamError::kCrcMismatch;
  }
  if (detail::get_u16(data + 6) != (v1 ? kLayoutVersionV1 : kLayoutVersion) ||
      detail::get_u16(data + 8) != static_cast<std::uint16_t>(kNumJoints) ||
      detail::get_u16(data + 10) != static_cast<std::uint16_t>(robot::kParamsPerJoint)) {
    return ParamError::kLayoutMismatch;
  }
  RobotIdentity id;
  bool terminated = false;
  for (std::size_t i = 0; i < kRobotNameSize; ++i) {
    const std::uint8_t c = data[12 + i];
    if (terminated && c != 0) {
      return ParamError::kBadName;  // padding must be NUL
    }
    if (c == 0) {
      terminated = true;
    } else if (c < 0x20 || c > 0x7E) {
      return ParamError::kBadName;
    }
    id.name[i] = static_cast<char>(c);
  }
  if (!terminated) {
    return ParamError::kBadName;
  }
  if (id.name != expected.name) {
    return ParamError::kRobotNameMismatch;
  }
  id.fingerprint = detail::get_u32(data + 36);
  if (id.fingerprint != expected.fingerprint) {
    return ParamError::kFingerprintMismatch;
  }
  const std::uint32_t flags = detail::get_u32(data + 40);
  // Format 1 knows only bit 0; its payload is always lumped in.
  const std::uint32_t known = v1 ? kFlagIdentified : (kFlagIdentified | kFlagPayloadLumped);
  if ((flags & ~known) != 0u) {
    return ParamError::kBadFlags;
  }
  std::array<double, kNumParams> pi{};
  for (std::size_t i = 0; i < kNumParams; ++i) {
    const std::uint64_t bits = detail::get_u64(data + kParamsOffset + 8 * i);
    if (!detail::finite_bits(bits)) {
      return ParamError::kNonFinite;
    }
    pi[i] = std::bit_cast<double>(bits);
    // Index 14·j + 9 is link j's mass, 14·j + 10 its armature (robot/rnea.hpp's layout).
    const std::size_t k = i % 14u;
    if (pi[i] > kMaxParamMagnitude || pi[i] < -kMaxParamMagnitude ||
        ((k == 9u || k == 10u) && pi[i] < 0.0)) {
      return ParamError::kOutOfRange;
    }
  }
  robot::Payload payload;
  const bool lumped = v1 || (flags & kFlagPayloadLumped) != 0u;
  if (!v1) {
    double v[kNumPayloadValues];
    bool any = false;
    for (std::size_t k = 0; k < kNumPayloadValues; ++k) {
      const std::uint64_t bits = detail::get_u64(data + kPayloadOffset + 8 * k);
      if (!detail::finite_bits(bits)) {
        return ParamError::kNonFinite;
      }
      v[k] = std::bit_cast<double>(bits);
      any = any || bits != 0u;  // also -0.0: the lumped block is written as all-zero bytes
    }
    payload = detail::payload_from_values(v);
    if ((lumped && any) || robot::validate_payload(payload) != robot::PayloadError::kOk) {
      return ParamError::kBadPayload;
    }
  }
  out.identity = id;
  out.flags = flags & kFlagIdentified;
  out.pi = pi;
  out.payload = payload;
  out.payload_lumped = lumped;
  return ParamError::kOk;
}

namespace detail {

// The header both formats share (format, layout, counts, name, fingerprint, flags).
inline void write_header(const ParamSet& set, std::uint16_t format, std::uint16_t layout,
                         std::uint32_t flags, std::uint8_t* buf) {
  for (std::size_t i = 0; i < 4; ++i) {
    buf[i] = kMagic[i];
  }
  put_u16(buf + 4, format);
  put_u16(buf + 6, layout);
  put_u16(buf + 8, static_cast<std::uint16_t>(kNumJoints));
  put_u16(buf + 10, static_cast<std::uint16_t>(robot::kParamsPerJoint));
  for (std::size_t i = 0; i + 1 < kRobotNameSize && set.identity.name[i] != '\0'; ++i) {
    buf[12 + i] = static_cast<std::uint8_t>(set.identity.name[i]);
  }
  put_u32(buf + 36, set.identity.fingerprint);
  put_u32(buf + 40, flags);
}

}  // namespace detail

// Serialises `set` in format 2 (kFileSize bytes): the arm's parameters and the payload (an
// all-zero payload block and flag bit 1 when the payload is lumped in). Returns the bytes
// written, 0 when capacity is too small.
inline std::size_t write_param_file(const ParamSet& set, std::uint8_t* buf, std::size_t capacity) {
  if (buf == nullptr || capacity < kFileSize) {
    return 0;
  }
  for (std::size_t i = 0; i < kFileSize; ++i) {
    buf[i] = 0;
  }
  const std::uint32_t flags = set.flags | (set.payload_lumped ? kFlagPayloadLumped : 0u);
  detail::write_header(set, kFormatVersion, kLayoutVersion, flags, buf);
  for (std::size_t i = 0; i < kNumParams; ++i) {
    detail::put_u64(buf + kParamsOffset + 8 * i, std::bit_cast<std::uint64_t>(set.pi[i]));
  }
  if (!set.payload_lumped) {
    double v[kNumPayloadValues];
    detail::payload_values(set.payload, v);
    for (std::size_t k = 0; k < kNumPayloadValues; ++k) {
      detail::put_u64(buf + kPayloadOffset + 8 * k, std::bit_cast<std::uint64_t>(v[k]));
    }
  }
  detail::put_u32(buf + kCrcOffset, crc32(buf, kCrcOffset));
  return kFileSize;
}

// Format 1 (kFileSizeV1 bytes): the whole model, the payload lumped into link 6 — what firmware
// before format 2 reads. Returns the bytes written, 0 when capacity is too small.
inline std::size_t write_param_file_v1(const ParamSet& set, std::uint8_t* buf,
                                       std::size_t capacity) {
  if (buf == nullptr || capacity < kFileSizeV1) {
    return 0;
  }
  for (std::size_t i = 0; i < kFileSizeV1; ++i) {
    buf[i] = 0;
  }
  detail::write_header(set, kFormatVersionV1, kLayoutVersionV1, set.flags & kFlagIdentified, buf);
  const robot::StdParams model = set.std_params();
  for (std::size_t i = 0; i < kNumParams; ++i) {
    detail::put_u64(buf + kParamsOffset + 8 * i,
                    std::bit_cast<std::uint64_t>(model(static_cast<Eigen::Index>(i))));
  }
  detail::put_u32(buf + kCrcOffsetV1, crc32(buf, kCrcOffsetV1));
  return kFileSizeV1;
}

// The parameters in force. Starts with a given set (the nominal/CAD one, or the compiled-in
// file); load() replaces it only when the new bytes pass every check, otherwise the previous
// parameters stay in force and the refusal is counted and kept for the status report.
class ParamStore {
 public:
  ParamStore(const RobotIdentity& expected, const ParamSet& initial)
      : expected_(expected), active_(initial) {}

  ParamError load(const std::uint8_t* data, std::size_t size) {
    ParamSet next;
    const ParamError e = parse_param_file(data, size, expected_, next);
    last_error_ = e;
    if (e != ParamError::kOk) {
      ++refused_;
      return e;
    }
    active_ = next;
    ++accepted_;
    return e;
  }
  const ParamSet& active() const { return active_; }
  ParamError last_error() const { return last_error_; }
  std::uint32_t refused_count() const { return refused_; }
  std::uint32_t accepted_count() const { return accepted_; }

 private:
  RobotIdentity expected_;
  ParamSet active_;
  ParamError last_error_ = ParamError::kOk;
  std::uint32_t refused_ = 0;
  std::uint32_t accepted_ = 0;
};

}  // namespace ffdrive::params
