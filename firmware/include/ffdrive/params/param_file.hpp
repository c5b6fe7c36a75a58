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
//   ParamError parse_param_file(data, size, expected_identity, ParamSet& out, ParamDetail* why)
//       format 1 or 2; every layout check, then the plausibility rules; out is written only
//       when the result is kOk, *why (optional) says what a refusal was about
//   ParamError plausibility(const ParamSet&, ParamDetail* why)   the plausibility rules alone:
//       link masses > 0, COM within 0.5 m, inertia about the COM positive definite with the
//       triangle inequalities, rotor inertia >= 0, friction dissipative, M(q) positive definite
//       on the check poses (docs/identification.md §6)
//   std::size_t describe(const ParamDetail&, char* buf, capacity)   the refusal's message,
//       naming the link or joint and the quantity (no heap, no printf)
//   std::size_t write_param_file(const ParamSet&, std::uint8_t* buf, std::size_t capacity)
//       format 2 (kFileSize bytes)
//   std::size_t write_param_file_v1(const ParamSet&, buf, capacity)   format 1, payload lumped
//       in (what firmware before format 2 reads; tools and tests)
//   const char* to_string(ParamError)                       one clear sentence per code
//   class ParamStore: the parameters in force; load() replaces them only with a valid file,
//       last_error() / last_detail() / last_message() say why one was refused

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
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
  // Plausibility (after every check above; docs/identification.md §6): a set no arm can have.
  kLinkMass,      // a link's mass not > 0
  kLinkCom,       // a link's centre of mass farther than kMaxLinkComDistance_m from its frame
  kLinkInertia,   // a link's inertia about its centre of mass not positive definite
  kLinkTriangle,  // a link's principal moments break the triangle inequality
  kFriction,      // a joint's Coulomb or viscous coefficient < 0, or its breakaway FC + FS < 0
  kRotorInertia,  // a joint's rotor inertia (armature N² J_m) < 0
  kMassMatrix,    // M(q) not positive definite at one of the check poses
};
inline constexpr ParamError kLastParamError = ParamError::kMassMatrix;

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
      return "parameter file holds a value out of range (|value| > 1e4 SI)";
    case ParamError::kBadFlags:
      return "parameter file sets reserved flag bits";
    case ParamError::kNullBuffer:
      return "no parameter data";
    case ParamError::kBadPayload:
      return "parameter file payload (load data) invalid: mass 0..10 kg, COM within 0.3 m of "
             "the flange, inertia symmetric positive semi-definite with the triangle "
             "inequalities, none without mass, and all zero when the payload is lumped in";
    case ParamError::kLinkMass:
      return "parameter file implausible: a link mass is not > 0";
    case ParamError::kLinkCom:
      return "parameter file implausible: a link centre of mass is more than 0.5 m from its "
             "frame";
    case ParamError::kLinkInertia:
      return "parameter file implausible: a link inertia about its centre of mass is not "
             "positive definite";
    case ParamError::kLinkTriangle:
      return "parameter file implausible: a link's principal moments break the triangle "
             "inequality";
    case ParamError::kFriction:
      return "parameter file implausible: a negative friction coefficient (Coulomb, viscous or "
             "breakaway)";
    case ParamError::kRotorInertia:
      return "parameter file implausible: a negative rotor inertia (armature)";
    case ParamError::kMassMatrix:
      return "parameter file implausible: the mass matrix M(q) is not positive definite at a "
             "check pose";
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

// --- plausibility ------------------------------------------------------------------------------
//
// A CRC-valid file can still hold a set no arm has (a zero mass, an inertia that makes M(q)
// indefinite, negative friction): the feedforward would then push the arm with torques of the
// wrong sign or size. Checked after every other rule, link by link (link/joint 1 first, and for
// each: mass, COM, inertia, triangle inequalities, rotor inertia, friction), then M(q) on the
// check poses. The rules and their reasons: docs/identification.md §6.

// A link's centre of mass (first moment / mass) at most this far from the origin of its own
// frame, which sits on its proximal joint axis (Craig's frames, robot/description.hpp). The arm
// reaches 0.5 m (a2 + d4): no link of it — the upper arm's COM is 0.11 m from J2 — and no
// payload lumped into link 6 (its COM within 0.3 m of the flange, the payload rule) puts its mass
// farther from its joint than the whole arm reaches. Beyond is a unit or sign error: a 1e4 kg m
// first moment on a 4 kg link is a COM 2.5 km away.
inline constexpr double kMaxLinkComDistance_m = 0.5;

// M(q) positive definite: every pivot d_k of its LDLᵀ factorisation (the inertia joint k feels
// with joints 1..k-1 free and k+1..6 locked) above this. With physical links a pivot is at least
// the smallest armature (N² J_m of J6, 6.25e-3 kg m²); 1e-6 kg m² is 6000 times below that and
// far above the rounding of M (about 1e-16 kg m²): a joint of 1e-6 kg m² would be accelerated at
// 1e6 rad/s² by a 1 N m torque error.
inline constexpr double kMinMassMatrixPivot_kgm2 = 1e-6;

// The poses M(q) is checked at: the zero pose and the paper's four teach points (Table 2,
// host_sim/data/gate_points.csv) in joint space [rad], in the gate path's order p3 p7 p8 p5, as
// its inverse kinematics solves them (params_file_test checks these against the IK of that
// file).
inline constexpr std::size_t kNumCheckPoses = 5;
inline constexpr const char* kCheckPoseNames[kNumCheckPoses] = {"zero", "p3", "p7", "p8", "p5"};
inline constexpr double kCheckPoses_rad[kNumCheckPoses][kNumJoints] = {
    {0.0, 0.0, 0.0, 0.0, 0.0, 0.0},
    {0.821186, 0.734255, 3.007839, 0.014592, 0.816839, -0.459527},     // p3
    {0.807467, -0.132002, 2.908721, -0.053834, 1.236858, -0.460569},   // p7
    {-0.329063, -0.100935, 2.888142, -0.055153, 1.235518, -0.459797},  // p8
    {-0.130138, 0.734396, 3.007765, 0.014512, 0.816929, -0.459600},    // p5
};

// What a refusal was about, for its message (describe()): the file-level checks set only the
// code; a plausibility rule also the link or joint, the check pose and the value found.
struct ParamDetail {
  ParamError error = ParamError::kOk;
  std::uint8_t link = 0;   // 1..6: the link (mass, COM, inertia) or joint (friction, rotor, M(q))
  std::uint8_t pose = 0;   // 1..kNumCheckPoses: the check pose (kMassMatrix)
  std::uint8_t param = 0;  // kFriction: robot::kFC, kFV or kFS (breakaway FC + FS)
  double value = 0.0;      // the quantity found, SI (see describe())
};

namespace detail {

inline ParamError refuse(ParamDetail* d, ParamError e, std::size_t link = 0, double value = 0.0,
                         std::uint8_t param = 0, std::size_t pose = 0) {
  if (d != nullptr) {
    d->error = e;
    d->link = static_cast<std::uint8_t>(link);
    d->pose = static_cast<std::uint8_t>(pose);
    d->param = param;
    d->value = value;
  }
  return e;
}

// Eigenvalues of a symmetric 3x3 matrix, ascending, in closed form (trigonometric method; for
// the messages only: the rules themselves are the minors tests of robot/payload.hpp).
inline void eigenvalues3(const Mat3<double>& a, double (&out)[3]) {
  const double p1 = a(0, 1) * a(0, 1) + a(0, 2) * a(0, 2) + a(1, 2) * a(1, 2);
  const double q = a.trace() / 3.0;
  const double p2 = (a(0, 0) - q) * (a(0, 0) - q) + (a(1, 1) - q) * (a(1, 1) - q) +
                    (a(2, 2) - q) * (a(2, 2) - q) + 2.0 * p1;
  if (!(p2 > 0.0)) {
    out[0] = out[1] = out[2] = q;
    return;
  }
  const double p = std::sqrt(p2 / 6.0);
  const Mat3<double> b = (a - q * Mat3<double>::Identity()) / p;
  const double det = b(0, 0) * (b(1, 1) * b(2, 2) - b(1, 2) * b(2, 1)) -
                     b(0, 1) * (b(1, 0) * b(2, 2) - b(1, 2) * b(2, 0)) +
                     b(0, 2) * (b(1, 0) * b(2, 1) - b(1, 1) * b(2, 0));
  const double r = det / 2.0 < -1.0 ? -1.0 : (det / 2.0 > 1.0 ? 1.0 : det / 2.0);
  const double phi = std::acos(r) / 3.0;
  const double hi = q + 2.0 * p * std::cos(phi);
  const double lo = q + 2.0 * p * std::cos(phi + 2.0 * 3.14159265358979323846 / 3.0);
  out[0] = lo;
  out[1] = 3.0 * q - hi - lo;
  out[2] = hi;
}

// The inertia of link j (0-based) of pi about its centre of mass, from the standard parameters:
// I_c = I_o − m (|c|² 1 − c cᵀ) with c = h / m (the parallel-axis theorem backwards), m > 0.
inline Mat3<double> inertia_about_com(const std::array<double, kNumParams>& pi, std::size_t j) {
  const std::size_t b = j * static_cast<std::size_t>(robot::kParamsPerJoint);
  Mat3<double> io;
  io << pi[b + robot::kXX], pi[b + robot::kXY], pi[b + robot::kXZ], pi[b + robot::kXY],
      pi[b + robot::kYY], pi[b + robot::kYZ], pi[b + robot::kXZ], pi[b + robot::kYZ],
      pi[b + robot::kZZ];
  const Vec3<double> h(pi[b + robot::kMX], pi[b + robot::kMY], pi[b + robot::kMZ]);
  const double m = pi[b + robot::kM];
  return io - (h.squaredNorm() * Mat3<double>::Identity() - h * h.transpose()) / m;
}

// The first joint (0-based) whose LDLᵀ pivot of the symmetric m is not above min_pivot, its
// pivot in `pivot`; kNumJoints when all are (m positive definite). Bounded: 6 pivots, no heap.
inline std::size_t first_small_pivot(const JointMat<double>& m, double min_pivot, double& pivot) {
  JointMat<double> l = JointMat<double>::Identity();
  JointVec<double> d = JointVec<double>::Zero();
  constexpr Eigen::Index n = static_cast<Eigen::Index>(kNumJoints);
  for (Eigen::Index k = 0; k < n; ++k) {
    double dk = m(k, k);
    for (Eigen::Index j = 0; j < k; ++j)
      dk -= l(k, j) * l(k, j) * d(j);
    if (!(dk > min_pivot)) {  // also NaN
      pivot = dk;
      return static_cast<std::size_t>(k);
    }
    d(k) = dk;
    for (Eigen::Index i = k + 1; i < n; ++i) {
      double v = m(i, k);
      for (Eigen::Index j = 0; j < k; ++j)
        v -= l(i, j) * l(k, j) * d(j);
      l(i, k) = v / dk;
    }
  }
  return kNumJoints;
}

}  // namespace detail

// The plausibility rules on a set (what parse_param_file checks after its other rules): kOk, or
// the first broken rule with its link/joint, pose and value in *why. M(q) is the whole model
// (set.std_params(): the arm plus its payload) on this firmware's kinematics (robot::nominal();
// the fingerprint check has tied a file to them).
inline ParamError plausibility(const ParamSet& set, ParamDetail* why = nullptr) {
  const std::array<double, kNumParams>& pi = set.pi;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const std::size_t b = j * static_cast<std::size_t>(robot::kParamsPerJoint);
    const std::size_t link = j + 1;
    const double m = pi[b + robot::kM];
    if (!(m > 0.0))
      return detail::refuse(why, ParamError::kLinkMass, link, m);
    const Vec3<double> h(pi[b + robot::kMX], pi[b + robot::kMY], pi[b + robot::kMZ]);
    // |h| <= r m on h and m scaled by the largest of their magnitudes: squared as they stand,
    // a 1e-171 kg m first moment and a 1e-172 kg mass both underflow to zero and a COM 17 m
    // away would pass. Written as "not within" so a NaN is refused too.
    const double scale = std::max(h.cwiseAbs().maxCoeff(), m);
    const Vec3<double> h_scaled = h / scale;
    const double m_scaled = m / scale;
    if (!(h_scaled.squaredNorm() <=
          kMaxLinkComDistance_m * kMaxLinkComDistance_m * m_scaled * m_scaled))
      return detail::refuse(why, ParamError::kLinkCom, link, h_scaled.norm() / m_scaled);
    const Mat3<double> ic = detail::inertia_about_com(pi, j);
    // The payload's rule (robot::inertia_rule), but definite: a link has extent in every
    // direction (a rod or a point is no casting).
    const robot::InertiaRule rule = robot::inertia_rule(ic, robot::inertia_tolerance(ic), true);
    if (rule != robot::InertiaRule::kOk) {
      double ev[3];
      detail::eigenvalues3(ic, ev);
      return rule == robot::InertiaRule::kNotPositive
                 ? detail::refuse(why, ParamError::kLinkInertia, link, ev[0])
                 : detail::refuse(why, ParamError::kLinkTriangle, link, ev[0] + ev[1] - ev[2]);
    }
    const double ia = pi[b + robot::kIA];
    if (!(ia >= 0.0))
      return detail::refuse(why, ParamError::kRotorInertia, link, ia);
    // Friction dissipates at every speed, F(q̇)·q̇ >= 0 (robot/rnea.hpp's friction law): Coulomb
    // and viscous >= 0 and the breakaway torque FC + FS >= 0. FS is the breakaway's EXCESS over
    // Coulomb and may be negative (identification fits it so against the plant's other shape).
    const double fc = pi[b + robot::kFC];
    const double fv = pi[b + robot::kFV];
    const double fs = pi[b + robot::kFS];
    if (!(fc >= 0.0))
      return detail::refuse(why, ParamError::kFriction, link, fc, robot::kFC);
    if (!(fv >= 0.0))
      return detail::refuse(why, ParamError::kFriction, link, fv, robot::kFV);
    if (!(fc + fs >= 0.0))
      return detail::refuse(why, ParamError::kFriction, link, fc + fs, robot::kFS);
  }
  // Links and drives physical one by one still leave M(q) to the whole chain (and to the
  // payload): positive definite on every check pose (paper eq. 16's M(q) must be invertible
  // for the arm to be an arm).
  const robot::RneaModel<double> model =
      robot::make_rnea_model<double>(robot::nominal(), set.std_params());
  robot::RneaData<double> data;
  for (std::size_t k = 0; k < kNumCheckPoses; ++k) {
    JointVec<double> q;
    for (std::size_t j = 0; j < kNumJoints; ++j)
      q(static_cast<Eigen::Index>(j)) = kCheckPoses_rad[k][j];
    double pivot = 0.0;
    const std::size_t bad = detail::first_small_pivot(robot::mass_matrix(model, data, q),
                                                      kMinMassMatrixPivot_kgm2, pivot);
    if (bad < kNumJoints)
      return detail::refuse(why, ParamError::kMassMatrix, bad + 1, pivot, 0, k + 1);
  }
  return detail::refuse(why, ParamError::kOk);
}

namespace detail {

// A bounded text writer into a caller's buffer (always NUL-terminated; no heap, no printf:
// newlib's printf allocates for floating point).
class TextWriter {
 public:
  TextWriter(char* buf, std::size_t capacity) : buf_(buf), cap_(capacity) {
    if (cap_ > 0)
      buf_[0] = '\0';
  }
  void put(char c) {
    if (buf_ != nullptr && n_ + 1 < cap_) {
      buf_[n_++] = c;
      buf_[n_] = '\0';
    }
  }
  void put(const char* s) {
    while (*s != '\0')
      put(*s++);
  }
  void put_uint(unsigned v) {
    char d[10];
    int k = 0;
    do {
      d[k++] = static_cast<char>('0' + v % 10u);
      v /= 10u;
    } while (v != 0u && k < 10);
    while (k > 0)
      put(d[--k]);
  }
  // Three significant digits as printf's %.3g would write them: 0, 4, 49.8, 0.0123, -2.5e+03.
  void put_number(double v) {
    if (v != v) {
      put("nan");
      return;
    }
    if (v < 0.0) {
      put('-');
      v = -v;
    }
    if (v == 0.0) {
      put('0');
      return;
    }
    if (v > 1.7976931348623157e308) {
      put("inf");
      return;
    }
    int e = 0;
    while (v >= 10.0) {  // bounded: at most 308 steps
      v /= 10.0;
      ++e;
    }
    while (v < 1.0) {  // at most 324 steps (the smallest denormal)
      v *= 10.0;
      --e;
    }
    unsigned digits = static_cast<unsigned>(v * 100.0 + 0.5);  // 100..1000
    if (digits >= 1000u) {
      digits = 100u;
      ++e;
    }
    const char ds[3] = {static_cast<char>('0' + digits / 100u),
                        static_cast<char>('0' + digits / 10u % 10u),
                        static_cast<char>('0' + digits % 10u)};
    int last = 2;  // the last digit written: trailing zeros dropped
    while (last > 0 && ds[last] == '0')
      --last;
    if (e >= -4 && e < 3) {
      if (e < 0) {
        put("0.");
        for (int z = -1; z > e; --z)
          put('0');
        for (int i = 0; i <= last; ++i)
          put(ds[i]);
        return;
      }
      for (int i = 0; i <= (last > e ? last : e); ++i) {
        if (i == e + 1)
          put('.');
        put(ds[i]);
      }
      return;
    }
    put(ds[0]);
    if (last > 0) {
      put('.');
      for (int i = 1; i <= last; ++i)
        put(ds[i]);
    }
    put(e < 0 ? "e-" : "e+");
    const unsigned ae = static_cast<unsigned>(e < 0 ? -e : e);
    if (ae < 10u)
      put('0');
    put_uint(ae);
  }
  std::size_t size() const { return n_; }

 private:
  char* buf_;
  std::size_t cap_;
  std::size_t n_ = 0;
};

}  // namespace detail

// The message of a refusal: to_string(code) for the file-level checks; for a plausibility rule a
// sentence naming the link or joint (1..6), the quantity, its value and the bound, e.g.
//   "parameter file implausible: link 1 mass 0 kg (must be > 0)"
//   "parameter file implausible: M(q) not positive definite at check pose 2 (p3): joint 2
//    pivot -49.8 kg m^2 (must be > 1e-06)"
// Written NUL-terminated into buf (cut at capacity - 1); returns the length written.
inline std::size_t describe(const ParamDetail& d, char* buf, std::size_t capacity) {
  detail::TextWriter w(buf, capacity);
  const char* head = "parameter file implausible: ";
  const auto link = [&](const char* what) {
    w.put(head);
    w.put(what);
    w.put(' ');
    w.put_uint(d.link);
    w.put(' ');
  };
  switch (d.error) {
    case ParamError::kLinkMass:
      link("link");
      w.put("mass ");
      w.put_number(d.value);
      w.put(" kg (must be > 0)");
      break;
    case ParamError::kLinkCom:
      link("link");
      w.put("centre of mass (first moment / mass) ");
      w.put_number(d.value);
      w.put(" m from its frame (must be <= 0.5 m)");
      break;
    case ParamError::kLinkInertia:
      link("link");
      w.put(
          "inertia about its centre of mass not positive definite: smallest principal "
          "moment ");
      w.put_number(d.value);
      w.put(" kg m^2 (must be > 0)");
      break;
    case ParamError::kLinkTriangle:
      link("link");
      w.put("principal moments break the triangle inequality: I1 + I2 - I3 = ");
      w.put_number(d.value);
      w.put(" kg m^2 (must be >= 0)");
      break;
    case ParamError::kRotorInertia:
      link("joint");
      w.put("rotor inertia (armature IA) ");
      w.put_number(d.value);
      w.put(" kg m^2 (must be >= 0)");
      break;
    case ParamError::kFriction:
      link("joint");
      w.put(d.param == robot::kFC   ? "Coulomb friction FC "
            : d.param == robot::kFV ? "viscous friction FV "
                                    : "breakaway friction FC + FS ");
      w.put_number(d.value);
      w.put(d.param == robot::kFV ? " N m s/rad (must be >= 0)" : " N m (must be >= 0)");
      break;
    case ParamError::kMassMatrix:
      w.put(head);
      w.put("M(q) not positive definite at check pose ");
      w.put_uint(d.pose);
      if (d.pose >= 1u && d.pose <= kNumCheckPoses) {
        w.put(" (");
        w.put(kCheckPoseNames[d.pose - 1u]);
        w.put(')');
      }
      w.put(": joint ");
      w.put_uint(d.link);
      w.put(" pivot ");
      w.put_number(d.value);
      w.put(" kg m^2 (must be > ");
      w.put_number(kMinMassMatrixPivot_kgm2);
      w.put(')');
      break;
    default:
      w.put(to_string(d.error));
      break;
  }
  return w.size();
}

namespace detail {

// Checks run in this order, so each fault gets the most specific code: size, magic, format
// version, size of that format, CRC (anything after it is known to be what was written),
// layout, identity, flags, values, payload; `next` is the set read (plausibility follows).
inline ParamError parse_layout(const std::uint8_t* data, std::size_t size,
                               const RobotIdentity& expected, ParamSet& next) {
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
    // Signs and physics are the plausibility rules' (below); here only the magnitude.
    if (pi[i] > kMaxParamMagnitude || pi[i] < -kMaxParamMagnitude) {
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
  next.identity = id;
  next.flags = flags & kFlagIdentified;
  next.pi = pi;
  next.payload = payload;
  next.payload_lumped = lumped;
  return ParamError::kOk;
}

}  // namespace detail

// Every check of the layout (detail::parse_layout), then the plausibility rules
// (plausibility()). `out` is written only on kOk; `why`, when given, says what a refusal
// was about (describe() makes its message). Bounded time, no heap, no exceptions.
inline ParamError parse_param_file(const std::uint8_t* data, std::size_t size,
                                   const RobotIdentity& expected, ParamSet& out,
                                   ParamDetail* why = nullptr) {
  ParamSet next;
  const ParamError e = detail::parse_layout(data, size, expected, next);
  if (e != ParamError::kOk)
    return detail::refuse(why, e);
  const ParamError p = plausibility(next, why);
  if (p != ParamError::kOk)
    return p;
  out = next;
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
    const ParamError e = parse_param_file(data, size, expected_, next, &last_detail_);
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
  // What the last load was refused for (link, pose, value), and its message (describe()).
  const ParamDetail& last_detail() const { return last_detail_; }
  std::size_t last_message(char* buf, std::size_t capacity) const {
    return describe(last_detail_, buf, capacity);
  }
  std::uint32_t refused_count() const { return refused_; }
  std::uint32_t accepted_count() const { return accepted_; }

 private:
  RobotIdentity expected_;
  ParamSet active_;
  ParamError last_error_ = ParamError::kOk;
  ParamDetail last_detail_;
  std::uint32_t refused_ = 0;
  std::uint32_t accepted_ = 0;
};

}  // namespace ffdrive::params
