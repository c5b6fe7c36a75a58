#pragma once
// The arm's rigid DH chain built into a Simbody matter subsystem: one body and one pin per
// row of the description (Craig's modified DH), the payload lumped into link 6. Simbody-typed:
// include it only from translation units that include Simbody (compiled as C++17 without
// NDEBUG, cmake/ffdrive.cmake), never from the rest of the code.

#include <Simbody.h>

#include <vector>

#include "ffdrive/robot/description.hpp"

namespace ffdrive::sim {

inline SimTK::Vec3 to_simtk(const Vec3<double>& v) {
  return SimTK::Vec3(v.x(), v.y(), v.z());
}

struct ChainLink {
  SimTK::MobilizedBody::Pin body;
  robot::LinkInertial inertial;  // what the body carries (link 6 with the payload)
};

// Adds the six links to `matter`, from Ground outward.
std::vector<ChainLink> add_dh_chain(SimTK::SimbodyMatterSubsystem& matter,
                                    const robot::Description& desc);

}  // namespace ffdrive::sim
