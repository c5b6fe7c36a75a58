// Simbody rigid chain from the DH description (see rigid_model.hpp).
#include "ffdrive/sim/rigid_model.hpp"

#include <Simbody.h>

#include <cmath>
#include <vector>

namespace ffdrive::sim {

namespace {

SimTK::Vec3 to_simtk(const Vec3<double>& v) {
  return SimTK::Vec3(v.x(), v.y(), v.z());
}

}  // namespace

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
  SimTK::MobilizedBody parent = m.matter.Ground();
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
    // Craig DH: F = RotX(alpha) TransX(a) RotZ(offset) in the parent; the pin
    // turns about z_F by q; the body frame is d further along z.
    // Built element-wise (temporary Rotation objects trip GCC's -Warray-bounds inside
    // Simbody's Vec.h at -O3).
    const double ca = std::cos(r.alpha_rad), sa = std::sin(r.alpha_rad);
    const double ct = std::cos(r.offset_rad), st = std::sin(r.offset_rad);
    const SimTK::Mat33 rf(ct, -st, 0.0, ca * st, ca * ct, -sa, sa * st, sa * ct, ca);
    const SimTK::Transform x_pf(SimTK::Rotation(rf, true), SimTK::Vec3(r.a_m, 0.0, 0.0));
    const SimTK::Transform x_bm(SimTK::Vec3(0.0, 0.0, -r.d_m));
    SimTK::MobilizedBody::Pin pin(parent, x_pf, body, x_bm);
    m.links.push_back(pin);
    m.inertials.push_back(l);
    parent = pin;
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
