#pragma once
// The two baselines of the benchmark, built from the same robot description as the firmware's
// RNEA: KDL's ChainIdSolver_RNE and Simbody's inverse dynamics. Rigid links only, payload
// lumped into link 6 -- neither library models the drives' armature or friction, so they are
// compared with a firmware model whose armature and friction are zero (make_rigid_description).
//
// Library types stay in the .cpp files (pimpl): Simbody's must be compiled as C++17 without
// NDEBUG, and this header is included by the C++20 benchmark sources.
//
// API
//   robot::Description make_rigid_description(const robot::Description&)
//       the same arm with zero rotor inertia and zero friction (rigid-body torques only)
//   class KdlInverseDynamics / SimbodyInverseDynamics
//     explicit X(const robot::Description&)
//     const JointVec<double>& inverse_dynamics(q, qd, qdd)   tau = M qdd + C qd + G [N m]

#include <memory>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::bench {

inline robot::Description make_rigid_description(const robot::Description& d) {
  robot::Description r = d;
  for (auto& dr : r.drives) {
    dr.rotor_inertia_kgm2 = 0.0;
    dr.coulomb_Nm = 0.0;
    dr.viscous_Nms_per_rad = 0.0;
    dr.stribeck_Nm = 0.0;
  }
  return r;
}

// KDL chain of Craig-DH segments; ChainIdSolver_RNE with preallocated joint arrays.
class KdlInverseDynamics {
 public:
  explicit KdlInverseDynamics(const robot::Description& d);
  ~KdlInverseDynamics();
  KdlInverseDynamics(const KdlInverseDynamics&) = delete;
  KdlInverseDynamics& operator=(const KdlInverseDynamics&) = delete;
  const JointVec<double>& inverse_dynamics(const JointVec<double>& q, const JointVec<double>& qd,
                                           const JointVec<double>& qdd);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  JointVec<double> tau_ = JointVec<double>::Zero();
};

// Simbody pin chain; per call: set Q and U, realize(Velocity), gravity as body forces,
// calcResidualForceIgnoringConstraints (all vectors preallocated).
class SimbodyInverseDynamics {
 public:
  explicit SimbodyInverseDynamics(const robot::Description& d);
  ~SimbodyInverseDynamics();
  SimbodyInverseDynamics(const SimbodyInverseDynamics&) = delete;
  SimbodyInverseDynamics& operator=(const SimbodyInverseDynamics&) = delete;
  const JointVec<double>& inverse_dynamics(const JointVec<double>& q, const JointVec<double>& qd,
                                           const JointVec<double>& qdd);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  JointVec<double> tau_ = JointVec<double>::Zero();
};

}  // namespace ffdrive::bench
