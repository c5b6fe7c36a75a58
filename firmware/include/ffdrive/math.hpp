#pragma once
// Scalar math seam of the core. Every numeric routine templated on the scalar S calls
// trigonometry and roots through these names, so a fixed-point type only has to add overloads
// in this namespace (declared before the template code that uses them is included: qualified
// calls are looked up at the template's definition) and the dynamics code stays unchanged.
//
//   ffdrive::math::sin(x), cos(x), sqrt(x), atan2(y, x), abs(x)
//
// The generic versions below forward to <cmath> for float and double; the Q31.32 fixed-point
// overloads (M3 variant) come with fixed/fixed_math.hpp, included here so that every template
// sees them wherever it is instantiated.

#include <cmath>
#include <type_traits>

#include "ffdrive/fixed/fixed_math.hpp"

namespace ffdrive::math {

// Plain enable_if rather than a concept: host files that include Simbody compile as C++17.
template <typename S>
using StdFloat = std::enable_if_t<std::is_floating_point_v<S>, S>;

template <typename S>
inline StdFloat<S> sin(S x) {
  return std::sin(x);
}
template <typename S>
inline StdFloat<S> cos(S x) {
  return std::cos(x);
}
template <typename S>
inline StdFloat<S> sqrt(S x) {
  return std::sqrt(x);
}
template <typename S>
inline StdFloat<S> atan2(S y, S x) {
  return std::atan2(y, x);
}
template <typename S>
inline StdFloat<S> abs(S x) {
  return std::abs(x);
}

}  // namespace ffdrive::math
