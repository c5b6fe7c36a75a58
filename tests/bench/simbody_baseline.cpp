// Simbody baseline: the arm as a chain of pins, inverse dynamics from the residual-force call.
// Compiled as C++17 without NDEBUG (Debian's Simbody ABI, cmake/ffdrive.cmake).
#include <Simbody.h>

#include <cmath>
#include <vector>

#include "baselines.hpp"

namespace ffdrive::bench {

namespace {

SimTK::Vec3 to_simtk(const Vec3<double>& v) {
  return SimTK::Vec3(v.x(), v.y(), v.z());
}

}  // namespace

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
  SimTK::MobilizedBody parent = m.matter.Ground();
  for (std::size_t i = 0; i < kNumJoints; ++i) {
    const robot::DhRow& r = d.dh[i];
    const robot::LinkInertial l = i + 1 == kNumJoints ? robot::link6_with_payload(d) : d.links[i];
    // Simbody's MassProperties take the inertia about the body origin.
    const Mat3<double> io =
        l.inertia_com_kgm2 + l.mass_kg * (l.com_m.squaredNorm() * Mat3<double>::Identity() -
                                          l.com_m * l.com_m.transpose());
    const SimTK::Inertia inertia(io(0, 0), io(1, 1), io(2, 2), io(0, 1), io(0, 2), io(1, 2));
    SimTK::Body::Rigid body(SimTK::MassProperties(l.mass_kg, to_simtk(l.com_m), inertia));
    // Craig DH row: fixed frame F = RotX(alpha) TransX(a) RotZ(offset) on the parent, the pin
    // turns about z_F by q, and the body origin is d further along that z (M = TransZ(-d) in
    // the body). Rotation built element-wise: R = RotX(alpha) RotZ(offset).
    const double ca = std::cos(r.alpha_rad), sa = std::sin(r.alpha_rad);
    const double ct = std::cos(r.offset_rad), st = std::sin(r.offset_rad);
    const SimTK::Mat33 rf(ct, -st, 0.0, ca * st, ca * ct, -sa, sa * st, sa * ct, ca);
    const SimTK::Transform x_pf(SimTK::Rotation(rf, true), SimTK::Vec3(r.a_m, 0.0, 0.0));
    const SimTK::Transform x_bm(SimTK::Vec3(0.0, 0.0, -r.d_m));
    SimTK::MobilizedBody::Pin pin(parent, x_pf, body, x_bm);
    m.links.push_back(pin);
    m.com_m.push_back(to_simtk(l.com_m));
    m.weight_N.push_back(l.mass_kg * to_simtk(d.gravity_m_s2));
    parent = pin;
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
