// Joint-torque regressor Y(q, qd, qdd) and the base-parameter reduction: Y pi equals the RNEA,
// the base regressor has full column rank, and the standard vector rebuilt from the base
// parameters reproduces the dynamics exactly.
#include <gtest/gtest.h>

#include <Eigen/QR>
#include <cstdio>
#include <random>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "ffdrive/sim/base_params.hpp"

namespace {

using ffdrive::JointVec;
using namespace ffdrive::robot;
namespace sim = ffdrive::sim;

struct State {
  JointVec<double> q, qd, qdd;
};

State random_state(const Description& d, std::mt19937_64& gen) {
  std::uniform_real_distribution<double> u(0.0, 1.0), pm(-1.0, 1.0);
  State s;
  for (int i = 0; i < 6; ++i) {
    s.q(i) = d.q_min_rad(i) + u(gen) * (d.q_max_rad(i) - d.q_min_rad(i));
    s.qd(i) = 3.0 * pm(gen);
    s.qdd(i) = 30.0 * pm(gen);
  }
  return s;
}

TEST(RobotRegressor, YTimesPiEqualsRneaWithin1e9Nm) {
  const Description& d = nominal();
  const RneaModel<double> model = make_rnea_model<double>(d);
  const StdParams pi = standard_parameters(d);
  RneaData<double> data;
  Regressor<double> y;
  std::mt19937_64 gen(4);
  double max_err = 0.0;
  for (int n = 0; n < 1000; ++n) {
    const State s = random_state(d, gen);
    regressor(model, data, s.q, s.qd, s.qdd, y);
    const JointVec<double> tau = inverse_dynamics(model, data, s.q, s.qd, s.qdd);
    max_err = std::max(max_err, (y * pi - tau).cwiseAbs().maxCoeff());
  }
  std::printf("Y pi vs RNEA: max |dtau| %.3g N m\n", max_err);
  EXPECT_LE(max_err, 1e-9);
}

TEST(RobotRegressor, LinearInArbitraryParameters) {
  // Y does not depend on pi: a random (non-physical) pi must also give Y pi = RNEA(pi).
  const Description& d = nominal();
  std::mt19937_64 gen(6);
  std::uniform_real_distribution<double> pm(-1.0, 1.0);
  StdParams pi;
  for (int k = 0; k < kNumStdParams; ++k) {
    pi(k) = pm(gen);
  }
  const RneaModel<double> model = make_rnea_model<double>(d, pi);
  RneaData<double> data;
  Regressor<double> y;
  double max_err = 0.0;
  for (int n = 0; n < 200; ++n) {
    const State s = random_state(d, gen);
    regressor(model, data, s.q, s.qd, s.qdd, y);
    const JointVec<double> tau = inverse_dynamics(model, data, s.q, s.qd, s.qdd);
    max_err = std::max(max_err, (y * pi - tau).cwiseAbs().maxCoeff());
  }
  EXPECT_LE(max_err, 1e-9);
}

TEST(RobotRegressor, BaseParametersFullRankAndExactRebuild) {
  const Description& d = nominal();
  const sim::BaseParams bp = sim::compute_base_params(d, 200, 1);
  std::printf("base parameters: %d of %d (smallest kept pivot %.3g, largest dropped %.3g)\n%s",
              bp.num_base, kNumStdParams, bp.smallest_kept_pivot, bp.largest_dropped_pivot,
              sim::describe(bp).c_str());
  // A clean gap between the structural zeros and the weakest identifiable combination.
  EXPECT_LT(bp.largest_dropped_pivot, 1e-12);
  EXPECT_GT(bp.smallest_kept_pivot, 1e-6);

  // The base regressor over fresh states (another seed) has full column rank.
  const RneaModel<double> model = make_rnea_model<double>(d);
  RneaData<double> data;
  Regressor<double> y;
  std::mt19937_64 gen(777);
  const int samples = 150;
  Eigen::MatrixXd w(6 * samples, bp.num_base);
  const StdParams pi = standard_parameters(d);
  const Eigen::VectorXd beta = sim::to_base(bp, pi);
  const StdParams pi_rebuilt = sim::from_base(bp, beta);
  const RneaModel<double> rebuilt = make_rnea_model<double>(d, pi_rebuilt);
  RneaData<double> data2;
  double max_yb = 0.0, max_rebuilt = 0.0;
  for (int n = 0; n < samples; ++n) {
    const State s = random_state(d, gen);
    regressor(model, data, s.q, s.qd, s.qdd, y);
    const Eigen::MatrixXd yb = sim::base_regressor(bp, y);
    w.middleRows(6 * n, 6) = yb;
    const JointVec<double> tau = inverse_dynamics(model, data, s.q, s.qd, s.qdd);
    max_yb = std::max(max_yb, (yb * beta - tau).cwiseAbs().maxCoeff());
    max_rebuilt =
        std::max(max_rebuilt,
                 (inverse_dynamics(rebuilt, data2, s.q, s.qd, s.qdd) - tau).cwiseAbs().maxCoeff());
  }
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(w);
  qr.setThreshold(1e-10);
  EXPECT_EQ(qr.rank(), bp.num_base);
  std::printf("Y_B beta vs RNEA %.3g N m; RNEA(from_base(beta)) vs RNEA %.3g N m\n", max_yb,
              max_rebuilt);
  EXPECT_LE(max_yb, 1e-9);
  EXPECT_LE(max_rebuilt, 1e-9);
  // The rebuilt vector is exactly beta on the base columns and zero elsewhere.
  for (int c : bp.dependent_columns) {
    EXPECT_EQ(pi_rebuilt(c), 0.0);
  }
  EXPECT_LE((sim::to_base(bp, pi_rebuilt) - beta).cwiseAbs().maxCoeff(), 1e-12);
}

}  // namespace
