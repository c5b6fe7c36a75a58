#pragma once
// The robot's operating envelope for the dynamics tests: random states inside Table 1's joint
// ranges, ±qd_max and ±qdd_max of the nominal description, and each joint's rated torque (the
// 0.2 % tolerance of the fixed-point tests is relative to it).

#include <cstddef>
#include <random>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::test {

struct Envelope {
  const robot::Description& d = robot::nominal();
  std::mt19937_64 rng{2026};
  std::uniform_real_distribution<double> u{-1.0, 1.0};

  void draw(JointVec<double>& q, JointVec<double>& qd, JointVec<double>& qdd) {
    for (Eigen::Index j = 0; j < 6; ++j) {
      const double mid = 0.5 * (d.q_max_rad(j) + d.q_min_rad(j));
      const double half = 0.5 * (d.q_max_rad(j) - d.q_min_rad(j));
      q(j) = mid + half * u(rng);
      qd(j) = d.qd_max_rad_s(j) * u(rng);
      qdd(j) = d.qdd_max_rad_s2(j) * u(rng);
    }
  }
};

inline JointVec<double> rated_Nm() {
  JointVec<double> r;
  for (std::size_t j = 0; j < kNumJoints; ++j)
    r(static_cast<Eigen::Index>(j)) = robot::nominal().drives[j].rated_joint_torque_Nm();
  return r;
}

}  // namespace ffdrive::test
