#pragma once
// A Simbody rigid chain built from the robot description, as an independent reference for the
// firmware's kinematics and RNEA (tests) and as a starting point for the elastic plant.
//
// API
//   class RigidModel
//     explicit RigidModel(const robot::Description&)   pin joints placed by the DH table,
//                                                       payload lumped into link 6
//     JointVec<double> inverse_dynamics(q, qd, qdd)    Simbody residual forces with gravity:
//                                                       rigid links only (no armature, no
//                                                       friction: Simbody's pins carry neither)
//     std::array<robot::Pose<double>, 6> body_frames(q)  link frames 1..6 in ground (= frame 0)
//     JointMat<double> mass_matrix(q)                  Simbody's M(q) (rigid links)
//
// Simbody types stay in the .cpp (Debian's Simbody must be compiled without NDEBUG).

#include <array>
#include <memory>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/kinematics.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::sim {

class RigidModel {
 public:
  explicit RigidModel(const robot::Description& desc);
  ~RigidModel();
  RigidModel(const RigidModel&) = delete;
  RigidModel& operator=(const RigidModel&) = delete;

  JointVec<double> inverse_dynamics(const JointVec<double>& q, const JointVec<double>& qd,
                                    const JointVec<double>& qdd);
  std::array<robot::Pose<double>, kNumJoints> body_frames(const JointVec<double>& q);
  JointMat<double> mass_matrix(const JointVec<double>& q);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ffdrive::sim
