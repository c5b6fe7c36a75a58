#include <gtest/gtest.h>

#include "ffdrive/version.hpp"

TEST(Version, PacksMajorAndMinor) {
  EXPECT_EQ(ffdrive::core_version() >> 16, ffdrive::kVersionMajor);
  EXPECT_EQ(ffdrive::core_version() & 0xFFFFu, ffdrive::kVersionMinor);
}
