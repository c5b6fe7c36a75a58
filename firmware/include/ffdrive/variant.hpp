#pragma once
// The scalar each firmware variant instantiates the core templates with: float on the M4F
// (single-precision FPU), Q15.16 on the M3 (no FPU; docs/fixed-point.md). One definition for
// the images, the golden-vector generator and the host tests of the M3 variant.

#include "ffdrive/fixed/q16.hpp"

namespace ffdrive {

using M4fScalar = float;
using M3Scalar = fixed::Q16;

}  // namespace ffdrive
