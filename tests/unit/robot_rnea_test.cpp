// RNEA of the arm: against Simbody's inverse dynamics, float against double, the properties of
// M(q) and C(q, qd) the paper's stability argument uses (eq. 6-7), the split terms, armature,
// friction, and no allocation inside the call.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cstdio>
#include <random>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "ffdrive/sim/rigid_model.hpp"

namespace {

using ffdrive::JointMat;
using ffdrive::JointVec;
using namespace ffdrive::robot;

struct State {
  JointVec<double> q, qd, qdd;
};

// Inside Table 1, |qd| <= 3 rad/s, |qdd| <= 30 rad/s^2.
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

// The rigid-link part only (what Simbody's pins model): no armature, no friction.
RneaModel<double> rigid_model(const Description& d) {
  StdParams pi = standard_parameters(d);
  for (int j = 0; j < 6; ++j) {
    for (int k = kIA; k <= kFS; ++k) {
      pi(j * kParamsPerJoint + k) = 0.0;
    }
  }
  return make_rnea_model<double>(d, pi);
}

TEST(RobotRnea, MatchesSimbodyOn1000RandomStatesWithin1e9Nm) {
  const Description& d = nominal();
  const RneaModel<double> model = rigid_model(d);
  RneaData<double> data;
  ffdrive::sim::RigidModel sim(d);
  std::mt19937_64 gen(2024);
  double max_err = 0.0, max_tau = 0.0;
  for (int n = 0; n < 1000; ++n) {
    const State s = random_state(d, gen);
    const JointVec<double> ref = sim.inverse_dynamics(s.q, s.qd, s.qdd);
    const JointVec<double>& tau = inverse_dynamics(model, data, s.q, s.qd, s.qdd);
    max_err = std::max(max_err, (tau - ref).cwiseAbs().maxCoeff());
    max_tau = std::max(max_tau, ref.cwiseAbs().maxCoeff());
  }
  std::printf("RNEA vs Simbody: max |dtau| %.3g N m over 1000 states (max |tau| %.1f N m)\n",
              max_err, max_tau);
  EXPECT_LE(max_err, 1e-9);
  EXPECT_GT(max_tau, 10.0);  // the states do exercise the dynamics
}

TEST(RobotRnea, MassMatrixMatchesSimbody) {
  const Description& d = nominal();
  const RneaModel<double> model = rigid_model(d);
  RneaData<double> data;
  ffdrive::sim::RigidModel sim(d);
  std::mt19937_64 gen(5);
  double max_err = 0.0;
  for (int n = 0; n < 100; ++n) {
    const State s = random_state(d, gen);
    max_err = std::max(
        max_err, (mass_matrix(model, data, s.q) - sim.mass_matrix(s.q)).cwiseAbs().maxCoeff());
  }
  std::printf("M(q) vs Simbody calcM: max entry error %.3g kg m^2\n", max_err);
  EXPECT_LE(max_err, 1e-12);
}

TEST(RobotRnea, FloatWithin1e4OfPeakTorque) {
  const Description& d = nominal();
  const RneaModel<double> md = make_rnea_model<double>(d);
  const RneaModel<float> mf = make_rnea_model<float>(d);
  RneaData<double> dd;
  RneaData<float> df;
  std::mt19937_64 gen(99);
  JointVec<double> worst = JointVec<double>::Zero();
  for (int n = 0; n < 1000; ++n) {
    const State s = random_state(d, gen);
    const JointVec<double> td = inverse_dynamics(md, dd, s.q, s.qd, s.qdd);
    const JointVec<float> tf =
        inverse_dynamics(mf, df, JointVec<float>(s.q.cast<float>()),
                         JointVec<float>(s.qd.cast<float>()), JointVec<float>(s.qdd.cast<float>()));
    for (int i = 0; i < 6; ++i) {
      const double rel = std::abs(static_cast<double>(tf(i)) - td(i)) /
                         d.drives[static_cast<std::size_t>(i)].peak_joint_torque_Nm();
      worst(i) = std::max(worst(i), rel);
    }
  }
  std::printf("float vs double, max |dtau| / peak per joint: %.2g %.2g %.2g %.2g %.2g %.2g\n",
              worst(0), worst(1), worst(2), worst(3), worst(4), worst(5));
  EXPECT_LE(worst.maxCoeff(), 1e-4);
}

TEST(RobotRnea, MassMatrixSymmetricPositiveDefinite) {
  const Description& d = nominal();
  const RneaModel<double> model = make_rnea_model<double>(d);
  RneaData<double> data;
  std::mt19937_64 gen(17);
  double min_eig = 1e9, max_asym = 0.0;
  for (int n = 0; n < 1000; ++n) {
    const State s = random_state(d, gen);
    const JointMat<double> m = mass_matrix(model, data, s.q);
    max_asym = std::max(max_asym, (m - m.transpose()).cwiseAbs().maxCoeff());
    Eigen::SelfAdjointEigenSolver<JointMat<double>> es(m);
    min_eig = std::min(min_eig, es.eigenvalues().minCoeff());
  }
  std::printf("M(q): max asymmetry %.3g, min eigenvalue %.4g kg m^2\n", max_asym, min_eig);
  EXPECT_LE(max_asym, 1e-12);
  EXPECT_GT(min_eig, 1e-3);  // armature alone puts >= 0.006 kg m^2 on each diagonal entry
}

// Ṁ - 2C skew (paper eq. 6-7). C is built from Christoffel symbols of the RNEA's own M(q) by
// central differences; then (a) C qd must equal the RNEA's velocity term, (b) Ṁ - 2C must be
// skew, (c) qd^T (Ṁ - 2 C qd) = 0 using the RNEA's C qd directly (energy balance).
TEST(RobotRnea, MdotMinus2CSkewSymmetric) {
  const Description& d = nominal();
  const RneaModel<double> model = make_rnea_model<double>(d);
  RneaData<double> data;
  std::mt19937_64 gen(23);
  constexpr double h = 1e-6;
  double max_cqd = 0.0, max_skew = 0.0, max_energy = 0.0;
  for (int n = 0; n < 50; ++n) {
    const State s = random_state(d, gen);
    std::array<JointMat<double>, 6> dm;  // dM/dq_k
    for (int k = 0; k < 6; ++k) {
      JointVec<double> qp = s.q, qm = s.q;
      qp(k) += h;
      qm(k) -= h;
      const JointMat<double> mp = mass_matrix(model, data, qp);
      const JointMat<double> mm = mass_matrix(model, data, qm);
      dm[static_cast<std::size_t>(k)] = (mp - mm) / (2.0 * h);
    }
    JointMat<double> mdot = JointMat<double>::Zero(), c = JointMat<double>::Zero();
    for (int k = 0; k < 6; ++k) {
      mdot += dm[static_cast<std::size_t>(k)] * s.qd(k);
    }
    for (int i = 0; i < 6; ++i) {
      for (int j = 0; j < 6; ++j) {
        for (int k = 0; k < 6; ++k) {
          c(i, j) +=
              0.5 *
              (dm[static_cast<std::size_t>(k)](i, j) + dm[static_cast<std::size_t>(j)](i, k) -
               dm[static_cast<std::size_t>(i)](j, k)) *
              s.qd(k);
        }
      }
    }
    const JointVec<double> cqd = coriolis(model, data, s.q, s.qd);
    max_cqd = std::max(max_cqd, (c * s.qd - cqd).cwiseAbs().maxCoeff());
    const JointMat<double> n_mat = mdot - 2.0 * c;
    max_skew = std::max(max_skew, (n_mat + n_mat.transpose()).cwiseAbs().maxCoeff());
    max_energy = std::max(max_energy, std::abs(s.qd.dot(mdot * s.qd - 2.0 * cqd)));
  }
  std::printf("Christoffel C qd vs RNEA %.3g, |N + N^T| %.3g, |qd^T (Mdot qd - 2 C qd)| %.3g\n",
              max_cqd, max_skew, max_energy);
  // Central differences of M with h = 1e-6: error ~1e-9 per entry times |qd| <= 3.
  EXPECT_LE(max_cqd, 1e-6);
  EXPECT_LE(max_skew, 1e-6);
  EXPECT_LE(max_energy, 1e-6);
}

TEST(RobotRnea, SplitTermsSumToFullAndMatchTheirDefinitions) {
  const Description& d = nominal();
  const RneaModel<double> model = make_rnea_model<double>(d);
  RneaData<double> data;
  std::mt19937_64 gen(31);
  double e_total = 0, e_in = 0, e_cor = 0, e_g = 0, e_f = 0;
  for (int n = 0; n < 1000; ++n) {
    const State s = random_state(d, gen);
    const TorqueTerms<double> t = inverse_dynamics_terms(model, data, s.q, s.qd, s.qdd);
    const JointVec<double> full = inverse_dynamics(model, data, s.q, s.qd, s.qdd);
    const JointVec<double> in = mass_matrix(model, data, s.q) * s.qdd;
    const JointVec<double> cor = coriolis(model, data, s.q, s.qd);
    const JointVec<double> g = gravity(model, data, s.q);
    JointVec<double> f;
    for (int i = 0; i < 6; ++i) {
      f(i) = friction_torque(model, i, s.qd(i));
    }
    e_total = std::max(e_total, (t.total - full).cwiseAbs().maxCoeff());
    e_in = std::max(e_in, (t.inertial - in).cwiseAbs().maxCoeff());
    e_cor = std::max(e_cor, (t.coriolis - cor).cwiseAbs().maxCoeff());
    e_g = std::max(e_g, (t.gravity - g).cwiseAbs().maxCoeff());
    e_f = std::max(e_f, (t.friction - f).cwiseAbs().maxCoeff());
  }
  EXPECT_LE(e_total, 1e-10);
  EXPECT_LE(e_in, 1e-10);
  EXPECT_LE(e_cor, 1e-10);
  EXPECT_LE(e_g, 1e-10);
  EXPECT_LE(e_f, 0.0);
}

TEST(RobotRnea, ArmatureAddsNSquaredJmOnTheDiagonal) {
  const Description& d = nominal();
  const RneaModel<double> with = make_rnea_model<double>(d);
  const RneaModel<double> without = rigid_model(d);
  RneaData<double> data;
  std::mt19937_64 gen(41);
  for (int n = 0; n < 100; ++n) {
    const State s = random_state(d, gen);
    const JointMat<double> m_with = mass_matrix(with, data, s.q);  // copy: data.mass is reused
    const JointMat<double> diff = m_with - mass_matrix(without, data, s.q);
    for (int i = 0; i < 6; ++i) {
      for (int j = 0; j < 6; ++j) {
        const double expect = i == j ? d.drives[static_cast<std::size_t>(i)].armature_kgm2() : 0.0;
        ASSERT_NEAR(diff(i, j), expect, 1e-14);
      }
    }
  }
  // Armature of J1: 80^2 * 2.6e-5 = 0.1664 kg m^2.
  EXPECT_NEAR(d.drives[0].armature_kgm2(), 0.1664, 1e-12);
}

TEST(RobotRnea, FrictionIsSmoothOddAndHasItsLimits) {
  const Description& d = nominal();
  const RneaModel<double> model = make_rnea_model<double>(d);
  for (int i = 0; i < 6; ++i) {
    const Drive& dr = d.drives[static_cast<std::size_t>(i)];
    EXPECT_EQ(friction_torque(model, i, 0.0), 0.0);
    for (double v : {1e-4, 0.01, 0.1, 1.0, 3.0}) {
      EXPECT_DOUBLE_EQ(friction_torque(model, i, -v), -friction_torque(model, i, v));
    }
    // Far above both shape velocities: Coulomb + viscous (breakaway excess faded to < 0.2 %).
    const double fast = friction_torque(model, i, 3.0);
    EXPECT_NEAR(fast, dr.coulomb_Nm + 3.0 * dr.viscous_Nms_per_rad,
                0.002 * (dr.coulomb_Nm + dr.stribeck_Nm));
    // Just past the smooth-sign zone the breakaway excess is still there.
    const double slow = friction_torque(model, i, 5.0 * dr.sign_smoothing_rad_s);
    EXPECT_GT(slow, dr.coulomb_Nm);
    // Inside the zone it is linear through zero (pre-sliding stiffness in velocity).
    const double tiny = 1e-5;
    const double slope = (dr.coulomb_Nm + dr.stribeck_Nm) / dr.sign_smoothing_rad_s;
    EXPECT_NEAR(friction_torque(model, i, tiny) / tiny, slope + dr.viscous_Nms_per_rad,
                1e-5 * slope);
  }
  // In the full call friction is exactly F(qd) on top of the rigid dynamics.
  RneaData<double> data;
  std::mt19937_64 gen(43);
  const RneaModel<double> rigid = rigid_model(d);
  for (int n = 0; n < 100; ++n) {
    const State s = random_state(d, gen);
    const JointVec<double> a = inverse_dynamics(model, data, s.q, s.qd, s.qdd);
    const JointVec<double> b = inverse_dynamics(rigid, data, s.q, s.qd, s.qdd);
    for (int i = 0; i < 6; ++i) {
      const double expect = d.drives[static_cast<std::size_t>(i)].armature_kgm2() * s.qdd(i) +
                            friction_torque(model, i, s.qd(i));
      ASSERT_NEAR(a(i) - b(i), expect, 1e-10);
    }
  }
}

TEST(RobotRnea, GravityAtZeroVelocityAndAccelerationIsTheFullCallWithoutFriction) {
  const Description& d = nominal();
  const RneaModel<double> model = make_rnea_model<double>(d);
  RneaData<double> data;
  JointVec<double> q;
  q << 0.3, 0.5, 2.0, 0.1, 0.7, -0.2;
  const JointVec<double> g = gravity(model, data, q);
  const JointVec<double> z = JointVec<double>::Zero();
  const JointVec<double> full = inverse_dynamics(model, data, q, z, z);
  EXPECT_LE((g - full).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_NEAR(g(0), 0.0, 1e-12);  // vertical J1 axis: gravity does no work on it
  // Upper arm vertical and elbow straight: no gravity torque on J2/J3 from the arm lying on
  // the vertical line beyond the small COM offsets -- check the horizontal arm is heavier.
  JointVec<double> q_h = JointVec<double>::Zero();
  q_h(1) = 90.0 * detail::kDeg;  // upper arm horizontal
  q_h(2) = 90.0 * detail::kDeg;  // straight elbow
  const JointVec<double> g_h = gravity(model, data, q_h);
  // About 36 N m with the 3 kg payload at ~0.6 m (docs/robot-model.md, torque budget).
  EXPECT_GT(std::abs(g_h(1)), 30.0);
  EXPECT_LT(std::abs(g_h(1)), d.drives[1].rated_joint_torque_Nm());
}

TEST(RobotRnea, CallsAllocateNothing) {
  const Description& d = nominal();
  const RneaModel<double> md = make_rnea_model<double>(d);
  const RneaModel<float> mf = make_rnea_model<float>(d);
  RneaData<double> dd;
  RneaData<float> df;
  std::mt19937_64 gen(1);
  const State s = random_state(d, gen);
  const JointVec<float> qf = s.q.cast<float>(), qdf = s.qd.cast<float>(),
                        qddf = s.qdd.cast<float>();
  Regressor<double> y;
  Eigen::internal::set_is_malloc_allowed(false);
  const double t0 = inverse_dynamics(md, dd, s.q, s.qd, s.qdd)(1);
  const double t1 = inverse_dynamics_terms(md, dd, s.q, s.qd, s.qdd).total(1);
  const double t2 = gravity(md, dd, s.q)(1);
  const double t3 = mass_matrix(md, dd, s.q)(1, 1);
  const double t4 = coriolis(md, dd, s.q, s.qd)(1);
  const float t5 = inverse_dynamics(mf, df, qf, qdf, qddf)(1);
  const float t6 = inverse_dynamics_terms(mf, df, qf, qdf, qddf).total(1);
  regressor(md, dd, s.q, s.qd, s.qdd, y);
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_NEAR(t0, t1, 1e-10);
  EXPECT_NE(t2 + t3 + t4, 0.0);
  EXPECT_NEAR(t5, t6, 1e-3f);
}

// The guard above only proves something if it fires on an allocation in this build.
TEST(RobotRneaDeathTest, MallocGuardIsArmed) {
  EXPECT_DEATH(
      {
        Eigen::internal::set_is_malloc_allowed(false);
        Eigen::MatrixXd m(8, 8);
        m.setZero();
        std::printf("%g\n", m(0, 0));
      },
      "");
}

}  // namespace
