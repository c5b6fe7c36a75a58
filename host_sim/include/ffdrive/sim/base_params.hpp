#pragma once
// Numerical reduction of the standard dynamic parameters (robot/rnea.hpp) to base parameters:
// a column-pivoted QR of the regressor stacked over random states, after Gautier (the paper's
// ref. [18]). Host only (dynamic sizes, strings).
//
// API
//   struct BaseParams                       which columns are base, and how the others regroup
//   BaseParams compute_base_params(const Description&, int num_samples = 200, seed = 1)
//   Eigen::VectorXd to_base(const BaseParams&, const StdParams& pi)     beta = pi_B + K pi_D
//   StdParams from_base(const BaseParams&, const Eigen::VectorXd& beta)
//       a standard vector reproducing beta exactly: pi_B = beta, the unidentifiable pi_D = 0,
//       so Y pi = Y_B beta for every state (feed it to make_rnea_model)
//   Eigen::MatrixXd base_regressor(const BaseParams&, const Regressor<double>& y)   Y_B
//   std::string param_name(int index)       "XX2", "MZ6", "IA1", "FC3" (joints counted from 1)
//   std::string describe(const BaseParams&) one line per base parameter with its combination
//
// With Y = [Y_B Y_D] (columns permuted) and Y_D = Y_B K on every state, Y pi = Y_B (pi_B + K pi_D).

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"

namespace ffdrive::sim {

struct BaseParams {
  int num_base = 0;
  std::vector<int> base_columns;       // standard-parameter indices, in pivot order
  std::vector<int> dependent_columns;  // the rest
  Eigen::MatrixXd combination;         // K: num_base x dependent_columns.size()
  double rank_tolerance = 0.0;         // relative to the largest |R_kk|
  double smallest_kept_pivot = 0.0;    // |R_kk| of the last base column / largest
  double largest_dropped_pivot = 0.0;  // |R_kk| of the first dropped column / largest
};

BaseParams compute_base_params(const robot::Description& desc, int num_samples = 200,
                               std::uint64_t seed = 1);
Eigen::VectorXd to_base(const BaseParams& bp, const robot::StdParams& pi);
robot::StdParams from_base(const BaseParams& bp, const Eigen::VectorXd& beta);
Eigen::MatrixXd base_regressor(const BaseParams& bp, const robot::Regressor<double>& y);
std::string param_name(int index);
std::string describe(const BaseParams& bp);

}  // namespace ffdrive::sim
