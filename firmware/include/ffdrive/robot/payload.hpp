#pragma once
// The payload as load data: what the controller is told is mounted on the flange, kept apart
// from the arm's own parameters (as industrial controllers have it), validated before use.
// docs/robot-model.md ("Payload as load data") gives the frame and the rules.
//
// API
//   struct Payload { mass_kg, com_m, inertia_com_kgm2 }   in the link-6 (flange) frame
//   PayloadError validate_payload(const Payload&)          kOk or the first rule it breaks
//   const char* to_string(PayloadError)
//   Payload no_payload()                                   nothing on the flange
//   Payload payload_of(const Description&)                 the description's payload fields
//   Payload scaled_payload(const Description&, double mass_kg)
//       the description's payload shape at another mass: same COM, inertia × mass / nominal
//   void set_payload(Description&, const Payload&)         writes the description's fields
//   InertialParams inertial_parameters(const Payload&)     its 10 standard parameters on link 6
//   InertiaRule inertia_rule(sym, tol, definite)           a body's inertia about its COM:
//       positive (semi-)definite and the triangle inequalities (the payload's rule; the
//       parameter file applies it, definite, to every link)
//
// Frame: the link-6 DH frame (robot/description.hpp), whose origin is the flange (d6 along z6
// from the wrist centre) and which turns with joint 6. com_m is the payload's centre of mass in
// that frame, inertia_com_kgm2 its inertia tensor about the COM along the link-6 axes.
//
// Linearity: the RNEA is linear in each link's 10 inertial parameters (robot/rnea.hpp), so a
// payload is exactly "arm parameters + payload parameters" on link 6: the parallel-axis theorem
// moves its inertia to the link-6 origin, I_o = I_c + m (|c|² 1 − c cᵀ), h = m c.

#include <array>
#include <cstdint>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::robot {

struct Payload {
  double mass_kg = 0.0;
  Vec3<double> com_m = Vec3<double>::Zero();             // link-6 frame, from the flange
  Mat3<double> inertia_com_kgm2 = Mat3<double>::Zero();  // about the COM, link-6 axes
};

// Limits of the load data this arm accepts: its rated payload is 3 kg (paper section 4.2);
// 10 kg bounds any gripper plus part it could lift at all. A COM farther than 0.3 m from the
// flange (over half the arm's reach) is a unit error, not a tool. 1 kg·m² about the COM: a
// 10 kg payload with all its mass 0.3 m from its COM has 0.9 kg·m².
inline constexpr double kMaxPayloadMass_kg = 10.0;
inline constexpr double kMaxPayloadComDistance_m = 0.3;
inline constexpr double kMaxPayloadInertia_kgm2 = 1.0;

enum class PayloadError : std::uint8_t {
  kOk = 0,
  kNonFinite,            // a NaN or infinite number
  kMassOutOfRange,       // mass below 0 or above kMaxPayloadMass_kg
  kComTooFar,            // COM farther than kMaxPayloadComDistance_m from the flange origin
  kInertiaNotSymmetric,  // inertia tensor not symmetric
  kInertiaOutOfRange,    // an entry above kMaxPayloadInertia_kgm2 in magnitude
  kInertiaNotPositive,   // inertia about the COM not positive semi-definite
  kTriangleInequality,   // principal moments break Ixx + Iyy >= Izz (or a cyclic one)
  kInertiaWithoutMass,   // zero mass with a non-zero inertia
};
inline constexpr PayloadError kLastPayloadError = PayloadError::kInertiaWithoutMass;

constexpr const char* to_string(PayloadError e) {
  switch (e) {
    case PayloadError::kOk:
      return "ok";
    case PayloadError::kNonFinite:
      return "payload holds a NaN or infinite value";
    case PayloadError::kMassOutOfRange:
      return "payload mass outside 0..10 kg";
    case PayloadError::kComTooFar:
      return "payload centre of mass more than 0.3 m from the flange";
    case PayloadError::kInertiaNotSymmetric:
      return "payload inertia tensor not symmetric";
    case PayloadError::kInertiaOutOfRange:
      return "payload inertia entry above 1 kg m^2";
    case PayloadError::kInertiaNotPositive:
      return "payload inertia not positive semi-definite";
    case PayloadError::kTriangleInequality:
      return "payload principal moments break the triangle inequality";
    case PayloadError::kInertiaWithoutMass:
      return "payload inertia without mass";
  }
  return "?";
}

namespace payload_detail {

// Finite test without <cmath> classification (x - x is NaN for NaN and ±Inf).
constexpr bool finite(double x) {
  return x - x == 0.0;
}
constexpr double abs(double x) {
  return x < 0.0 ? -x : x;
}

// A symmetric 3x3 matrix is positive semi-definite iff ALL its principal minors (the three
// diagonal entries, the three 2x2 ones, the determinant) are >= 0; no eigen solver needed.
// tol (>= 0) absorbs rounding in the caller's numbers, in units of the matrix entries.
inline bool positive_semidefinite(const Mat3<double>& a, double tol) {
  const double tol2 = tol * tol;
  const double tol3 = tol2 * tol;
  for (int i = 0; i < 3; ++i) {
    if (a(i, i) < -tol)
      return false;
  }
  const double m01 = a(0, 0) * a(1, 1) - a(0, 1) * a(0, 1);
  const double m02 = a(0, 0) * a(2, 2) - a(0, 2) * a(0, 2);
  const double m12 = a(1, 1) * a(2, 2) - a(1, 2) * a(1, 2);
  if (m01 < -tol2 || m02 < -tol2 || m12 < -tol2)
    return false;
  // The determinant by cofactors along row 0 (no <Eigen/LU> in the core).
  const double det = a(0, 0) * m12 - a(0, 1) * (a(0, 1) * a(2, 2) - a(1, 2) * a(0, 2)) +
                     a(0, 2) * (a(0, 1) * a(1, 2) - a(1, 1) * a(0, 2));
  return det >= -tol3;
}

// A symmetric 3x3 matrix is positive definite iff its three leading principal minors are > 0
// (Sylvester's criterion).
inline bool positive_definite(const Mat3<double>& a) {
  const double m01 = a(0, 0) * a(1, 1) - a(0, 1) * a(0, 1);
  const double det = a(0, 0) * (a(1, 1) * a(2, 2) - a(1, 2) * a(1, 2)) -
                     a(0, 1) * (a(0, 1) * a(2, 2) - a(1, 2) * a(0, 2)) +
                     a(0, 2) * (a(0, 1) * a(1, 2) - a(1, 1) * a(0, 2));
  return a(0, 0) > 0.0 && m01 > 0.0 && det > 0.0;
}

}  // namespace payload_detail

// The rules of a rigid body's inertia about its centre of mass, shared by the payload's load
// data (validate_payload) and the links of a parameter file (params/param_file.hpp).
enum class InertiaRule : std::uint8_t {
  kOk = 0,
  kNotPositive,  // not positive semi-definite (positive definite when asked for)
  kTriangle,     // principal moments break I1 + I2 >= I3 (or a cyclic one)
};

inline double largest_entry(const Mat3<double>& i) {
  double scale = 0.0;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c)
      scale = payload_detail::abs(i(r, c)) > scale ? payload_detail::abs(i(r, c)) : scale;
  }
  return scale;
}

// Rounding allowance of the rules: 1e-12 of the largest entry (CAD values typed with a dozen
// digits).
inline double inertia_tolerance(const Mat3<double>& i) {
  return 1e-12 * largest_entry(i);
}

// `sym` (symmetric) positive semi-definite within tol — positive definite if `definite` (a body
// whose mass does not all lie on one line) — and its principal moments satisfying the triangle
// inequalities. Both without an eigen solver: with Σ = tr(I)/2·1 − I (the second moment of the
// mass about its COM), I1 + I2 − I3 = 2 Σ3 and cyclic, so they hold iff Σ is positive
// semi-definite: the same minors test, no principal axes needed.
inline InertiaRule inertia_rule(const Mat3<double>& sym, double tol, bool definite) {
  if (definite ? !payload_detail::positive_definite(sym)
               : !payload_detail::positive_semidefinite(sym, tol))
    return InertiaRule::kNotPositive;
  const Mat3<double> sigma = 0.5 * sym.trace() * Mat3<double>::Identity() - sym;
  if (!payload_detail::positive_semidefinite(sigma, tol))
    return InertiaRule::kTriangle;
  return InertiaRule::kOk;
}

// Checks in this order, so each payload gets the most specific code: finite, mass, COM,
// inertia symmetric, in range, positive semi-definite, triangle inequalities, zero mass.
inline PayloadError validate_payload(const Payload& p) {
  using payload_detail::abs;
  using payload_detail::finite;
  bool all_finite = finite(p.mass_kg);
  for (int i = 0; i < 3; ++i) {
    all_finite = all_finite && finite(p.com_m(i));
    for (int k = 0; k < 3; ++k)
      all_finite = all_finite && finite(p.inertia_com_kgm2(i, k));
  }
  if (!all_finite)
    return PayloadError::kNonFinite;
  if (p.mass_kg < 0.0 || p.mass_kg > kMaxPayloadMass_kg)
    return PayloadError::kMassOutOfRange;
  if (p.com_m.squaredNorm() > kMaxPayloadComDistance_m * kMaxPayloadComDistance_m)
    return PayloadError::kComTooFar;
  const Mat3<double>& i = p.inertia_com_kgm2;
  const double scale = largest_entry(i);
  const double tol = inertia_tolerance(i);
  if (abs(i(0, 1) - i(1, 0)) > tol || abs(i(0, 2) - i(2, 0)) > tol || abs(i(1, 2) - i(2, 1)) > tol)
    return PayloadError::kInertiaNotSymmetric;
  if (scale > kMaxPayloadInertia_kgm2)
    return PayloadError::kInertiaOutOfRange;
  // Semi-definite: no payload at all (zero inertia) is a valid payload.
  switch (inertia_rule(0.5 * (i + i.transpose()), tol, false)) {
    case InertiaRule::kOk:
      break;
    case InertiaRule::kNotPositive:
      return PayloadError::kInertiaNotPositive;
    case InertiaRule::kTriangle:
      return PayloadError::kTriangleInequality;
  }
  if (p.mass_kg == 0.0 && scale != 0.0)
    return PayloadError::kInertiaWithoutMass;
  return PayloadError::kOk;
}

inline Payload no_payload() {
  return Payload{};
}

inline Payload payload_of(const Description& d) {
  return Payload{d.payload_kg, d.payload_com_m, d.payload_inertia_com_kgm2};
}

inline void set_payload(Description& d, const Payload& p) {
  d.payload_kg = p.mass_kg;
  d.payload_com_m = p.com_m;
  d.payload_inertia_com_kgm2 = p.inertia_com_kgm2;
}

// The description's payload shape at another mass: same COM, inertia scaled with the mass (the
// same body, denser or lighter). Mass 0 gives no payload (zero inertia).
inline Payload scaled_payload(const Description& d, double mass_kg) {
  Payload p = payload_of(d);
  const double ratio = d.payload_kg > 0.0 ? mass_kg / d.payload_kg : 0.0;
  p.mass_kg = mass_kg;
  p.inertia_com_kgm2 = d.payload_kg > 0.0 ? Mat3<double>(p.inertia_com_kgm2 * ratio)
                                          : Mat3<double>(Mat3<double>::Zero());
  if (mass_kg == 0.0) {
    p.com_m.setZero();
    p.inertia_com_kgm2.setZero();
  }
  return p;
}

// The 10 inertial standard parameters of one link, robot/rnea.hpp's order and frame.
inline constexpr int kNumInertialParams = 10;
using InertialParams = std::array<double, kNumInertialParams>;  // XX XY XZ YY YZ ZZ MX MY MZ M

// Of a rigid body given by mass, COM and inertia about the COM in the link frame: inertia moved
// to the link origin by the parallel-axis theorem, first moment m c, mass.
inline InertialParams inertial_parameters(double mass_kg, const Vec3<double>& com_m,
                                          const Mat3<double>& inertia_com_kgm2) {
  const Mat3<double> io =
      inertia_com_kgm2 +
      mass_kg * (com_m.squaredNorm() * Mat3<double>::Identity() - com_m * com_m.transpose());
  return InertialParams{io(0, 0),
                        io(0, 1),
                        io(0, 2),
                        io(1, 1),
                        io(1, 2),
                        io(2, 2),
                        mass_kg * com_m.x(),
                        mass_kg * com_m.y(),
                        mass_kg * com_m.z(),
                        mass_kg};
}

inline InertialParams inertial_parameters(const Payload& p) {
  return inertial_parameters(p.mass_kg, p.com_m, p.inertia_com_kgm2);
}

}  // namespace ffdrive::robot
