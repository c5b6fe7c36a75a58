#pragma once
// Fixed-size types shared by the whole core. Every numeric routine is templated on the scalar S
// (double for reference, float for the M4F image, a Q-format fixed point for the M3 image).

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>

namespace ffdrive {

inline constexpr std::size_t kNumJoints = 6;  // the paper's 6-DOF arm
inline constexpr double kTick_s = 1e-3;       // interpolation / control period T (paper §3.3)

template <typename S>
using Vec3 = Eigen::Matrix<S, 3, 1>;
template <typename S>
using Mat3 = Eigen::Matrix<S, 3, 3>;
template <typename S>
using JointVec = Eigen::Matrix<S, static_cast<int>(kNumJoints), 1>;
template <typename S>
using JointMat = Eigen::Matrix<S, static_cast<int>(kNumJoints), static_cast<int>(kNumJoints)>;

}  // namespace ffdrive
