// The payload as load data (robot/payload.hpp, robot/rnea.hpp): every validation rule refuses
// with its own code, and the model built as arm parameters + payload parameters on link 6 is
// the lumped model of the description (link6_with_payload) to 1e-12.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <string>

#include "ffdrive/robot/payload.hpp"
#include "ffdrive/robot/rnea.hpp"

using namespace ffdrive;
using robot::Payload;
using robot::PayloadError;

namespace {

Payload box(double m, double cx, double cy, double cz, double ixx, double iyy, double izz) {
  Payload p;
  p.mass_kg = m;
  p.com_m = Vec3<double>(cx, cy, cz);
  p.inertia_com_kgm2 = Vec3<double>(ixx, iyy, izz).asDiagonal();
  return p;
}

// A physical payload: a solid box of random size and mass, rotated, with a random COM.
Payload random_payload(std::mt19937_64& g) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const double m = 10.0 * u(g);
  const double a = 0.02 + 0.2 * u(g), b = 0.02 + 0.2 * u(g), c = 0.02 + 0.2 * u(g);
  const Vec3<double> d(m * (b * b + c * c) / 12.0, m * (a * a + c * c) / 12.0,
                       m * (a * a + b * b) / 12.0);
  const Mat3<double> r =
      Eigen::AngleAxisd(6.0 * u(g), Vec3<double>(u(g), u(g), u(g) + 0.1).normalized())
          .toRotationMatrix();
  Payload p;
  p.mass_kg = m;
  p.com_m = Vec3<double>(0.1 * (u(g) - 0.5), 0.1 * (u(g) - 0.5), 0.2 * u(g));
  p.inertia_com_kgm2 = r * d.asDiagonal() * r.transpose();
  p.inertia_com_kgm2 = 0.5 * (p.inertia_com_kgm2 + p.inertia_com_kgm2.transpose()).eval();
  return p;
}

}  // namespace

TEST(Payload, NominalNoneAndScaledPayloadsAreValid) {
  EXPECT_EQ(robot::validate_payload(robot::payload_of(robot::nominal())), PayloadError::kOk);
  EXPECT_EQ(robot::validate_payload(robot::no_payload()), PayloadError::kOk);
  const Payload zero = robot::scaled_payload(robot::nominal(), 0.0);
  EXPECT_EQ(robot::validate_payload(zero), PayloadError::kOk);
  EXPECT_EQ(zero.inertia_com_kgm2, Mat3<double>::Zero());
  const Payload half = robot::scaled_payload(robot::nominal(), 1.5);
  EXPECT_EQ(half.com_m, robot::nominal().payload_com_m);
  EXPECT_DOUBLE_EQ(half.inertia_com_kgm2(0, 0),
                   0.5 * robot::nominal().payload_inertia_com_kgm2(0, 0));
  // The nominal mass reproduces the description's payload bit for bit.
  const Payload same = robot::scaled_payload(robot::nominal(), 3.0);
  EXPECT_EQ(same.inertia_com_kgm2, robot::nominal().payload_inertia_com_kgm2);
  // Boundaries are inside: 10 kg, 0.3 m, a thin rod (Izz = 0, Ixx + Iyy = Izz... equalities).
  EXPECT_EQ(robot::validate_payload(box(10.0, 0.0, 0.0, 0.3, 0.1, 0.1, 0.0)), PayloadError::kOk);
  EXPECT_EQ(robot::validate_payload(box(2.0, 0.0, 0.0, 0.1, 0.1, 0.2, 0.3)), PayloadError::kOk);
  std::mt19937_64 g(7);
  for (int i = 0; i < 1000; ++i)
    ASSERT_EQ(robot::validate_payload(random_payload(g)), PayloadError::kOk) << i;
}

TEST(Payload, EveryRuleRefusesWithItsOwnCode) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const Payload ok = robot::payload_of(robot::nominal());
  auto with = [&](auto change) {
    Payload p = ok;
    change(p);
    return robot::validate_payload(p);
  };
  EXPECT_EQ(with([&](Payload& p) { p.mass_kg = nan; }), PayloadError::kNonFinite);
  EXPECT_EQ(with([&](Payload& p) { p.com_m.y() = inf; }), PayloadError::kNonFinite);
  EXPECT_EQ(with([&](Payload& p) { p.inertia_com_kgm2(2, 1) = -inf; }), PayloadError::kNonFinite);
  EXPECT_EQ(with([](Payload& p) { p.mass_kg = -0.001; }), PayloadError::kMassOutOfRange);
  EXPECT_EQ(with([](Payload& p) { p.mass_kg = 10.001; }), PayloadError::kMassOutOfRange);
  EXPECT_EQ(with([](Payload& p) { p.com_m = Vec3<double>(0.2, 0.2, 0.1); }),
            PayloadError::kComTooFar);  // 0.3 m from the flange
  EXPECT_EQ(with([](Payload& p) { p.inertia_com_kgm2(0, 1) = 1e-4; }),
            PayloadError::kInertiaNotSymmetric);
  EXPECT_EQ(with([](Payload& p) { p.inertia_com_kgm2(1, 1) = 1.5; }),
            PayloadError::kInertiaOutOfRange);
  EXPECT_EQ(with([](Payload& p) { p.inertia_com_kgm2(2, 2) = -0.001; }),
            PayloadError::kInertiaNotPositive);
  // Positive diagonal, but a product of inertia too large: indefinite.
  EXPECT_EQ(with([](Payload& p) {
              p.inertia_com_kgm2(0, 1) = 0.004;
              p.inertia_com_kgm2(1, 0) = 0.004;
            }),
            PayloadError::kInertiaNotPositive);
  // Positive definite, but Ixx + Iyy < Izz: no mass distribution has these moments.
  EXPECT_EQ(robot::validate_payload(box(2.0, 0.0, 0.0, 0.1, 0.01, 0.01, 0.03)),
            PayloadError::kTriangleInequality);
  EXPECT_EQ(robot::validate_payload(box(0.0, 0.0, 0.0, 0.1, 0.001, 0.001, 0.001)),
            PayloadError::kInertiaWithoutMass);
  // Distinct messages.
  std::set<std::string> seen;
  for (int c = 0; c <= static_cast<int>(robot::kLastPayloadError); ++c)
    EXPECT_TRUE(seen.insert(robot::to_string(static_cast<PayloadError>(c))).second) << c;
}

// model(arm + payload) is the lumped nominal model: the parameters and the torques.
TEST(Payload, ArmPlusPayloadEqualsTheLumpedModel) {
  const robot::Description& d = robot::nominal();
  const robot::StdParams lumped = robot::standard_parameters(d);
  const robot::StdParams split =
      robot::with_payload(robot::arm_parameters(d), robot::payload_of(d));
  EXPECT_LT((split - lumped).cwiseAbs().maxCoeff(), 1e-12);
  // Links 1-5 and the drives are untouched by the payload; only link 6's ten differ.
  const robot::StdParams arm = robot::arm_parameters(d);
  EXPECT_EQ(arm.head(5 * robot::kParamsPerJoint), lumped.head(5 * robot::kParamsPerJoint));
  EXPECT_LT((robot::without_payload(lumped, robot::payload_of(d)) - arm).cwiseAbs().maxCoeff(),
            1e-12);
  EXPECT_NEAR(arm(5 * robot::kParamsPerJoint + robot::kM), 0.2, 1e-15);  // the flange alone
  const robot::ModelParams mp = robot::nominal_model_params(d);
  EXPECT_LT((mp.model() - lumped).cwiseAbs().maxCoeff(), 1e-12);

  const robot::RneaModel<double> a = robot::make_rnea_model<double>(d);
  const robot::RneaModel<double> b = robot::make_rnea_model<double>(d, split);
  robot::RneaData<double> da, db;
  std::mt19937_64 g(3);
  std::uniform_real_distribution<double> u(-2.0, 2.0);
  for (int i = 0; i < 200; ++i) {
    JointVec<double> q, qd, qdd;
    for (Eigen::Index j = 0; j < 6; ++j) {
      q(j) = u(g);
      qd(j) = 2.0 * u(g);
      qdd(j) = 20.0 * u(g);
    }
    const JointVec<double> ta = robot::inverse_dynamics(a, da, q, qd, qdd);
    const JointVec<double> tb = robot::inverse_dynamics(b, db, q, qd, qdd);
    EXPECT_LT((ta - tb).cwiseAbs().maxCoeff(), 1e-12 * (1.0 + ta.cwiseAbs().maxCoeff())) << i;
  }
}

// Any payload: with_payload is the parallel-axis lumping of link6_with_payload.
TEST(Payload, AnyPayloadLumpsLikeTheParallelAxisTheorem) {
  std::mt19937_64 g(11);
  for (int i = 0; i < 200; ++i) {
    robot::Description d = robot::nominal();
    const Payload p = random_payload(g);
    robot::set_payload(d, p);
    const robot::StdParams lumped = robot::standard_parameters(d);
    const robot::StdParams split = robot::with_payload(robot::arm_parameters(d), p);
    EXPECT_LT((split - lumped).cwiseAbs().maxCoeff(), 1e-12) << i;
  }
  // In-place rebuild of one link equals building the model from the parameters.
  const robot::Description& d = robot::nominal();
  robot::RneaModel<float> m = robot::make_rnea_model<float>(d, robot::arm_parameters(d));
  const robot::StdParams model = robot::standard_parameters(d);
  robot::set_link_parameters(m, 5, robot::link_parameters(model, 5));
  const robot::RneaModel<float> ref = robot::make_rnea_model<float>(d, model);
  EXPECT_EQ(m.mass_kg[5], ref.mass_kg[5]);
  EXPECT_EQ(m.first_moment_kgm[5], ref.first_moment_kgm[5]);
  EXPECT_EQ(m.inertia_origin_kgm2[5], ref.inertia_origin_kgm2[5]);
}
