// Simbody baseline: the arm as a chain of pins, inverse dynamics from the residual-force call.
// Compiled as C++17 without NDEBUG (Debian's Simbody ABI, cmake/ffdrive.cmake).
#include <Simbody.h>

#include <cmath>
#include <vector>

#include "baselines.hpp"
#include "ffdrive/sim/simbody_chain.hpp"

namespace ffdrive::bench {

using sim::to_simtk;

struct SimbodyInverseDynamics::Impl {
  SimTK::MultibodySystem system;
  SimTK::SimbodyMatterSubsystem matter{system};
  std::vector<SimTK::MobilizedBody> links;
  std::vector<SimTK::Vec3> com_m;  // in the body frame
  std::vector<SimTK::Vec3> weight_N;
  SimTK::State state;
  // Preallocated once: a user running this every tick would not allocate per call either.
  SimTK::Vector applied_mobility{static_cast<int>(kNumJoints), 0.0};
  SimTK::Vector_<SimTK::SpatialVec> body_forces;
  SimTK::Vector udot{static_cast<int>(kNumJoints), 0.0};
  SimTK::Vector residual{static_cast<int>(kNumJoints), 0.0};
};

SimbodyInverseDynamics::SimbodyInverseDynamics(const robot::Description& d)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  for (const sim::ChainLink& c : sim::add_dh_chain(m.matter, d)) {
    m.links.push_back(c.body);
    m.com_m.push_back(to_simtk(c.inertial.com_m));
    m.weight_N.push_back(c.inertial.mass_kg * to_simtk(d.gravity_m_s2));
  }
  m.system.realizeTopology();
  m.state = m.system.getDefaultState();
  m.body_forces.resize(m.matter.getNumBodies());
  m.body_forces.setToZero();
}

SimbodyInverseDynamics::~SimbodyInverseDynamics() = default;

const JointVec<double>& SimbodyInverseDynamics::inverse_dynamics(const JointVec<double>& q,
                                                                 const JointVec<double>& qd,
                                                                 const JointVec<double>& qdd) {
  Impl& m = *impl_;
  SimTK::Vector& sq = m.state.updQ();
  SimTK::Vector& su = m.state.updU();
  for (int i = 0; i < static_cast<int>(kNumJoints); ++i) {
    sq[i] = q(i);
    su[i] = qd(i);
    m.udot[i] = qdd(i);
  }
  m.system.realize(m.state, SimTK::Stage::Velocity);
  // Gravity as a force m g at each COM: (moment about the body origin, force), in ground.
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const SimTK::MobilizedBody& b = m.links[i];
    const SimTK::Vec3 com_g = b.getBodyRotation(m.state) * m.com_m[i];
    m.body_forces[b.getMobilizedBodyIndex()] =
        SimTK::SpatialVec(com_g % m.weight_N[i], m.weight_N[i]);
  }
  m.matter.calcResidualForceIgnoringConstraints(m.state, m.applied_mobility, m.body_forces, m.udot,
                                                m.residual);
  for (int i = 0; i < static_cast<int>(kNumJoints); ++i) {
    tau_(i) = m.residual[i];
  }
  return tau_;
}

}  // namespace ffdrive::bench
