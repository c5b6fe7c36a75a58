// Q3.28 angles (firmware/include/ffdrive/traj/angle_q28.hpp): range, rounding, refusals.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>

#include "ffdrive/traj/angle_q28.hpp"

namespace {

using ffdrive::JointVec;
using ffdrive::traj::angle_q28;
using ffdrive::traj::AngleStatus;
using ffdrive::traj::JointVecQ28;
using ffdrive::traj::q28_to_rad;
using ffdrive::traj::rad_to_q28;

constexpr double kLsb_rad = 1.0 / 268435456.0;  // 2^-28

TEST(TrajAngleQ28, RoundTripWithinHalfAnLsb) {
  for (double x = -7.999; x <= 7.999; x += 0.0137) {
    angle_q28 q = 0;
    ASSERT_EQ(rad_to_q28(x, q), AngleStatus::kOk) << x;
    EXPECT_LE(std::abs(q28_to_rad<double>(q) - x), 0.5 * kLsb_rad + 1e-15) << x;
  }
  angle_q28 q = 0;
  ASSERT_EQ(rad_to_q28(1.0, q), AngleStatus::kOk);
  EXPECT_EQ(q, 268435456);
  ASSERT_EQ(rad_to_q28(-0.5, q), AngleStatus::kOk);
  EXPECT_EQ(q, -134217728);
  ASSERT_EQ(rad_to_q28(1.5 * kLsb_rad, q), AngleStatus::kOk);
  EXPECT_EQ(q, 2) << "half away from zero";
  ASSERT_EQ(rad_to_q28(-1.5 * kLsb_rad, q), AngleStatus::kOk);
  EXPECT_EQ(q, -2);
}

TEST(TrajAngleQ28, CoversJ6PlusMinusTwoPi) {
  const double two_pi = 2.0 * 3.14159265358979323846;
  angle_q28 q = 0;
  ASSERT_EQ(rad_to_q28(two_pi, q), AngleStatus::kOk);
  EXPECT_NEAR(q28_to_rad<double>(q), two_pi, kLsb_rad);
  ASSERT_EQ(rad_to_q28(-two_pi, q), AngleStatus::kOk);
  EXPECT_NEAR(q28_to_rad<double>(q), -two_pi, kLsb_rad);
  // The edge: 2^31 - 1 LSB is accepted, one LSB beyond is not.
  ASSERT_EQ(rad_to_q28(2147483647.0 * kLsb_rad, q), AngleStatus::kOk);
  EXPECT_EQ(q, INT32_MAX);
  ASSERT_EQ(rad_to_q28(-2147483647.0 * kLsb_rad, q), AngleStatus::kOk);
  EXPECT_EQ(q, -INT32_MAX);
}

TEST(TrajAngleQ28, RefusesNonFiniteAndOutOfRange) {
  angle_q28 q = 1234;
  EXPECT_EQ(rad_to_q28(std::numeric_limits<double>::quiet_NaN(), q), AngleStatus::kNotFinite);
  EXPECT_EQ(rad_to_q28(std::numeric_limits<double>::infinity(), q), AngleStatus::kNotFinite);
  EXPECT_EQ(rad_to_q28(-std::numeric_limits<double>::infinity(), q), AngleStatus::kNotFinite);
  EXPECT_EQ(rad_to_q28(8.0, q), AngleStatus::kOutOfRange);
  EXPECT_EQ(rad_to_q28(-8.0000001, q), AngleStatus::kOutOfRange);
  EXPECT_EQ(rad_to_q28(1e300, q), AngleStatus::kOutOfRange);
  EXPECT_EQ(rad_to_q28(std::numeric_limits<float>::quiet_NaN(), q), AngleStatus::kNotFinite);
  EXPECT_EQ(rad_to_q28(std::numeric_limits<float>::infinity(), q), AngleStatus::kNotFinite);
  EXPECT_EQ(rad_to_q28(8.0f, q), AngleStatus::kOutOfRange) << "8.0f rounds to 2^31";
  EXPECT_EQ(rad_to_q28(7.9999990f, q), AngleStatus::kOk);
  q = 1234;
  EXPECT_EQ(rad_to_q28(9.0f, q), AngleStatus::kOutOfRange);
  EXPECT_EQ(q, 1234) << "untouched on refusal";
}

TEST(TrajAngleQ28, VectorConversionNamesTheBadJoint) {
  JointVec<double> v;
  v << 0.1, -0.2, 0.3, std::nan(""), 0.5, 0.6;
  JointVecQ28 out = JointVecQ28::Constant(7);
  std::size_t bad = 99;
  EXPECT_EQ(rad_to_q28(v, out, &bad), AngleStatus::kNotFinite);
  EXPECT_EQ(bad, 3u);
  EXPECT_EQ(out(0), 7) << "nothing written on refusal";
  v(3) = 0.4;
  ASSERT_EQ(rad_to_q28(v, out, &bad), AngleStatus::kOk);
  EXPECT_NEAR(q28_to_rad<double>(out)(3), 0.4, kLsb_rad);
}

TEST(TrajAngleQ28, WideSumsConvertExactly) {
  // Five-point sums reach tens of 2^31: the split conversion must stay exact in double.
  const std::int64_t big = std::int64_t{30} * INT32_MAX + 12345;
  EXPECT_EQ(q28_to_rad<double>(big), static_cast<double>(big) * kLsb_rad);
  EXPECT_EQ(q28_to_rad<double>(-big), -static_cast<double>(big) * kLsb_rad);
  EXPECT_EQ(q28_to_rad<double>(INT64_MIN), -32.0 * 1073741824.0);
  EXPECT_NEAR(q28_to_rad<float>(big), static_cast<double>(big) * kLsb_rad, 1e-5);
}

}  // namespace
