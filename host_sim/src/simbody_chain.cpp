// The rigid DH chain in Simbody (see simbody_chain.hpp).
#include "ffdrive/sim/simbody_chain.hpp"

// Named here so the build compiles this unit as a Simbody one (C++17, no NDEBUG).
#include <Simbody.h>

#include <cmath>

namespace ffdrive::sim {

std::vector<ChainLink> add_dh_chain(SimTK::SimbodyMatterSubsystem& matter,
                                    const robot::Description& desc) {
  std::vector<ChainLink> links;
  SimTK::MobilizedBody parent = matter.Ground();
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const robot::DhRow& r = desc.dh[i];
    const robot::LinkInertial l =
        i + 1 == kNumJoints ? robot::link6_with_payload(desc) : desc.links[i];
    // Inertia about the body origin (Simbody's MassProperties convention).
    const Mat3<double> io =
        l.inertia_com_kgm2 + l.mass_kg * (l.com_m.squaredNorm() * Mat3<double>::Identity() -
                                          l.com_m * l.com_m.transpose());
    const SimTK::Inertia inertia(io(0, 0), io(1, 1), io(2, 2), io(0, 1), io(0, 2), io(1, 2));
    SimTK::Body::Rigid body(SimTK::MassProperties(l.mass_kg, to_simtk(l.com_m), inertia));
    // Craig DH: F = RotX(alpha) TransX(a) RotZ(offset) in the parent; the pin turns about z_F
    // by q; the body frame is d further along z. Built element-wise (temporary Rotation objects
    // trip GCC's -Warray-bounds inside Simbody's Vec.h at -O3).
    const double ca = std::cos(r.alpha_rad), sa = std::sin(r.alpha_rad);
    const double ct = std::cos(r.offset_rad), st = std::sin(r.offset_rad);
    const SimTK::Mat33 rf(ct, -st, 0.0, ca * st, ca * ct, -sa, sa * st, sa * ct, ca);
    const SimTK::Transform x_pf(SimTK::Rotation(rf, true), SimTK::Vec3(r.a_m, 0.0, 0.0));
    const SimTK::Transform x_bm(SimTK::Vec3(0.0, 0.0, -r.d_m));
    SimTK::MobilizedBody::Pin pin(parent, x_pf, body, x_bm);
    links.push_back(ChainLink{pin, l});
    parent = pin;
  }
  return links;
}

}  // namespace ffdrive::sim
