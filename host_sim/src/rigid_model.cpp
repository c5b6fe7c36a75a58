// Simbody rigid chain from the DH description (see rigid_model.hpp).
#include "ffdrive/sim/rigid_model.hpp"

#include <Simbody.h>

#include <cmath>
#include <vector>

#include "ffdrive/sim/simbody_chain.hpp"

namespace ffdrive::sim {

struct RigidModel::Impl {
  SimTK::MultibodySystem system;
  SimTK::SimbodyMatterSubsystem matter{system};
  std::vector<SimTK::MobilizedBody> links;
  std::vector<robot::LinkInertial> inertials;
  SimTK::Vec3 gravity;
  SimTK::State state;

  void set_state(const JointVec<double>& q, const JointVec<double>& qd) {
    for (std::size_t i = 0; i < kNumJoints; ++i) {
      const Eigen::Index e = static_cast<Eigen::Index>(i);
      links[i].setOneQ(state, 0, q(e));
      links[i].setOneU(state, 0, qd(e));
    }
    system.realize(state, SimTK::Stage::Velocity);
  }
};

RigidModel::RigidModel(const robot::Description& desc) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.gravity = to_simtk(desc.gravity_m_s2);
  for (const ChainLink& c : add_dh_chain(m.matter, desc)) {
    m.links.push_back(c.body);
    m.inertials.push_back(c.inertial);
  }
  m.system.realizeTopology();
  m.state = m.system.getDefaultState();
}

RigidModel::~RigidModel() = default;

JointVec<double> RigidModel::inverse_dynamics(const JointVec<double>& q, const JointVec<double>& qd,
                                              const JointVec<double>& qdd) {
  Impl& m = *impl_;
  m.set_state(q, qd);
  SimTK::Vector applied_mobility(static_cast<int>(kNumJoints), 0.0);
  SimTK::Vector_<SimTK::SpatialVec> body_forces(m.matter.getNumBodies(),
                                                SimTK::SpatialVec(SimTK::Vec3(0), SimTK::Vec3(0)));
  // Gravity as applied body forces: m g at the COM, i.e. at the body origin
  // plus a moment.
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const SimTK::MobilizedBody& b = m.links[i];
    const SimTK::Vec3 com_g = b.getBodyRotation(m.state) * to_simtk(m.inertials[i].com_m);
    const SimTK::Vec3 force = m.inertials[i].mass_kg * m.gravity;
    body_forces[b.getMobilizedBodyIndex()] = SimTK::SpatialVec(com_g % force, force);
  }
  SimTK::Vector udot(static_cast<int>(kNumJoints));
  for (int i = 0; i < static_cast<int>(kNumJoints); ++i) {
    udot[i] = qdd(i);
  }
  SimTK::Vector residual;
  m.matter.calcResidualForceIgnoringConstraints(m.state, applied_mobility, body_forces, udot,
                                                residual);
  JointVec<double> tau;
  for (int i = 0; i < static_cast<int>(kNumJoints); ++i) {
    tau(i) = residual[i];
  }
  return tau;
}

std::array<robot::Pose<double>, kNumJoints> RigidModel::body_frames(const JointVec<double>& q) {
  Impl& m = *impl_;
  m.set_state(q, JointVec<double>::Zero());
  std::array<robot::Pose<double>, kNumJoints> out;
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const SimTK::Transform& x = m.links[i].getBodyTransform(m.state);
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        out[i].R(r, c) = x.R()[r][c];
      }
      out[i].p(r) = x.p()[r];
    }
  }
  return out;
}

JointMat<double> RigidModel::mass_matrix(const JointVec<double>& q) {
  Impl& m = *impl_;
  m.set_state(q, JointVec<double>::Zero());
  SimTK::Matrix mm;
  m.matter.calcM(m.state, mm);
  JointMat<double> out;
  for (int r = 0; r < static_cast<int>(kNumJoints); ++r) {
    for (int c = 0; c < static_cast<int>(kNumJoints); ++c) {
      out(r, c) = mm(r, c);
    }
  }
  return out;
}

}  // namespace ffdrive::sim
