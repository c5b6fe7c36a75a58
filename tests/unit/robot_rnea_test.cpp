// RNEA of the arm: against Simbody's inverse dynamics, float against double, the properties of
// M(q) and C(q, qd) the paper's stability argument uses (eq. 6-7), the split terms, armature,
// friction, and no allocation inside the call.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdio>
#include <random>
#include <utility>
#include <vector>

#include "ffdrive/fixed/fixed.hpp"
#include "ffdrive/math.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/dh_structure.hpp"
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

// The states the DH recursion is compared on: random ones inside Table 1 up to the
// description's joint speeds and accelerations, and the envelope's corners (every joint at a
// limit of q, and at +-qd_max, +-qdd_max in 64 sign patterns per q corner: 4096 states).
std::vector<State> dh_states(const Description& d) {
  std::vector<State> out;
  std::mt19937_64 gen(77);
  std::uniform_real_distribution<double> u(0.0, 1.0), pm(-1.0, 1.0);
  for (int n = 0; n < 1000; ++n) {
    State s;
    for (int i = 0; i < 6; ++i) {
      s.q(i) = d.q_min_rad(i) + u(gen) * (d.q_max_rad(i) - d.q_min_rad(i));
      s.qd(i) = d.qd_max_rad_s(i) * pm(gen);
      s.qdd(i) = d.qdd_max_rad_s2(i) * pm(gen);
    }
    out.push_back(s);
  }
  for (int corner = 0; corner < 64; ++corner) {
    for (int signs = 0; signs < 64; ++signs) {
      State s;
      for (int i = 0; i < 6; ++i) {
        s.q(i) = ((corner >> i) & 1) != 0 ? d.q_max_rad(i) : d.q_min_rad(i);
        s.qd(i) = ((signs >> i) & 1) != 0 ? d.qd_max_rad_s(i) : -d.qd_max_rad_s(i);
        const bool up = (((signs >> ((i + 3) % 6)) ^ (corner >> ((i + 1) % 6))) & 1) != 0;
        s.qdd(i) = up ? d.qdd_max_rad_s2(i) : -d.qdd_max_rad_s2(i);
      }
      out.push_back(s);
    }
  }
  return out;
}

template <typename S>
JointVec<S> cast(const JointVec<double>& v) {
  return v.cast<S>();
}

// The DH-structured recursion against the generic one (full 3x3 rotations, any DH table) in
// the same scalar: every function, on random states and at the envelope corners. The bounds are
// the measured figures x 10 (printed).
TEST(RobotRnea, DhRecursionMatchesGenericInDouble) {
  const Description& d = nominal();
  const RneaModel<double> model = make_rnea_model<double>(d);
  RneaData<double> dh, gen;
  double e_tau = 0, e_g = 0, e_c = 0, e_m = 0, e_terms = 0, max_tau = 0;
  const std::vector<State> states = dh_states(d);
  for (const State& s : states) {
    const JointVec<double> a = inverse_dynamics(model, dh, s.q, s.qd, s.qdd);
    const JointVec<double> b = generic::inverse_dynamics(model, gen, s.q, s.qd, s.qdd);
    e_tau = std::max(e_tau, (a - b).cwiseAbs().maxCoeff());
    max_tau = std::max(max_tau, b.cwiseAbs().maxCoeff());
    e_g = std::max(
        e_g, (gravity(model, dh, s.q) - generic::gravity(model, gen, s.q)).cwiseAbs().maxCoeff());
    e_c = std::max(e_c, (coriolis(model, dh, s.q, s.qd) - generic::coriolis(model, gen, s.q, s.qd))
                            .cwiseAbs()
                            .maxCoeff());
    const TorqueTerms<double> ta = inverse_dynamics_terms(model, dh, s.q, s.qd, s.qdd);
    const TorqueTerms<double>& tb = generic::inverse_dynamics_terms(model, gen, s.q, s.qd, s.qdd);
    for (const auto& [x, y] :
         {std::pair{&ta.inertial, &tb.inertial}, std::pair{&ta.coriolis, &tb.coriolis},
          std::pair{&ta.gravity, &tb.gravity}, std::pair{&ta.friction, &tb.friction},
          std::pair{&ta.total, &tb.total}})
      e_terms = std::max(e_terms, (*x - *y).cwiseAbs().maxCoeff());
  }
  for (int n = 0; n < 200; ++n) {
    const State& s = states[static_cast<std::size_t>(n * 25)];
    e_m = std::max(e_m, (mass_matrix(model, dh, s.q) - generic::mass_matrix(model, gen, s.q))
                            .cwiseAbs()
                            .maxCoeff());
  }
  std::printf(
      "DH vs generic, double: tau %.3g, G %.3g, C qd %.3g, terms %.3g N m (largest |tau| %.4g N "
      "m); M(q) %.3g kg m^2\n",
      e_tau, e_g, e_c, e_terms, max_tau, e_m);
  EXPECT_GT(max_tau, 500.0);  // the corners do reach the envelope's torques
  // Measured 4.6e-13, 1.4e-14, 8.5e-14, 3.4e-13 N m and 4.4e-16 kg m^2.
  EXPECT_LE(e_tau, 5e-12);
  EXPECT_LE(e_g, 2e-13);
  EXPECT_LE(e_c, 1e-12);
  EXPECT_LE(e_terms, 4e-12);
  EXPECT_LE(e_m, 5e-15);
}

// The same in float and Q31.32 (the M4F and M3 scalars), relative to the largest |tau| of the
// state for float, absolute for Q31.32 (its resolution is absolute).
template <typename S>
void dh_against_generic(double& worst_rel, double& worst_abs) {
  const Description& d = nominal();
  const RneaModel<S> model = make_rnea_model<S>(d);
  RneaData<S> dh, gen;
  worst_rel = 0.0;
  worst_abs = 0.0;
  for (const State& s : dh_states(d)) {
    const JointVec<S> q = cast<S>(s.q), qd = cast<S>(s.qd), qdd = cast<S>(s.qdd);
    const JointVec<double> a = inverse_dynamics(model, dh, q, qd, qdd).template cast<double>();
    const JointVec<double> b =
        generic::inverse_dynamics(model, gen, q, qd, qdd).template cast<double>();
    const double e = (a - b).cwiseAbs().maxCoeff();
    worst_abs = std::max(worst_abs, e);
    worst_rel = std::max(worst_rel, e / b.cwiseAbs().maxCoeff());
  }
}

TEST(RobotRnea, DhRecursionMatchesGenericInFloat) {
  double rel = 0, abs = 0;
  dh_against_generic<float>(rel, abs);
  std::printf(
      "DH vs generic, float: max |dtau| %.3g N m, relative to the state's largest |tau| "
      "%.3g\n",
      abs, rel);
  EXPECT_LE(rel, 5e-6);  // measured 4.8e-7
}

TEST(RobotRnea, DhRecursionMatchesGenericInFixedPoint) {
  double rel = 0, abs = 0;
  ffdrive::fixed::reset_saturation_counters();
  dh_against_generic<ffdrive::fixed::Fixed>(rel, abs);
  std::printf("DH vs generic, Q31.32: max |dtau| %.3g N m (relative %.3g); saturations %u\n", abs,
              rel, ffdrive::fixed::saturation_counters().total());
  EXPECT_EQ(ffdrive::fixed::saturation_counters().total(), 0u);
  EXPECT_LE(abs, 8e-8);  // measured 7.2e-9 N m
}

// The float sin/cos of the link angles (math::sincos: one reduction, two polynomials) against
// double, densely over |x| <= 8 rad (beyond every joint angle plus offset), and the exact
// quadrant boundaries; beyond 8192 rad and for NaN it is the library's.
TEST(RobotRnea, FloatSinCosOfTheLinkAngles) {
  double worst = 0.0;
  for (int i = -2'000'000; i <= 2'000'000; ++i) {
    const float x = static_cast<float>(i) * 4e-6f;
    float s = 0.0f, c = 0.0f;
    ffdrive::math::sincos(x, s, c);
    const double xd = static_cast<double>(x);
    worst = std::max(worst, std::abs(static_cast<double>(s) - std::sin(xd)));
    worst = std::max(worst, std::abs(static_cast<double>(c) - std::cos(xd)));
  }
  std::printf("float sincos vs double over |x| <= 8 rad: max error %.3g\n", worst);
  EXPECT_LE(worst, 8e-7);  // measured 7.8e-8
  for (int k = -5; k <= 5; ++k) {
    float s = 0.0f, c = 0.0f;
    const double xd = k * 1.5707963267948966;
    ffdrive::math::sincos(static_cast<float>(xd), s, c);
    EXPECT_NEAR(s, std::sin(xd), 2e-7) << k;
    EXPECT_NEAR(c, std::cos(xd), 2e-7) << k;
  }
  float s = 0.0f, c = 0.0f;
  ffdrive::math::sincos(1e5f, s, c);
  EXPECT_EQ(s, std::sin(1e5f));
  EXPECT_EQ(c, std::cos(1e5f));
  ffdrive::math::sincos(std::nanf(""), s, c);
  EXPECT_TRUE(std::isnan(s) && std::isnan(c));
}

// The structure is checked against the description: a twist outside {0, +-90 deg} or a length
// where the compiled structure has none is refused with its row, and no model is built.
TEST(RobotRnea, DhStructureCheckNamesTheRow) {
  EXPECT_EQ(check_dh_structure(nominal()).error, DhError::kOk);
  struct Case {
    std::size_t row;
    int field;  // 0 a, 1 alpha, 2 d
    double value;
    DhError expect;
  };
  const Case cases[] = {
      {1, 0, 0.01, DhError::kLengthA},                // a1
      {3, 0, 0.02, DhError::kLengthA},                // a3
      {2, 2, 0.03, DhError::kLengthD},                // d3
      {0, 2, 0.10, DhError::kLengthD},                // d1
      {4, 1, 45.0 * detail::kDeg, DhError::kTwist},   // alpha4
      {2, 1, -90.0 * detail::kDeg, DhError::kTwist},  // alpha2: +-90 but not the compiled 0
      {3, 1, 90.0 * detail::kDeg, DhError::kTwist},   // alpha3: sign flipped
      {5, 2, std::nan(""), DhError::kNotFinite},
  };
  for (const Case& c : cases) {
    Description bad = nominal();
    DhRow& r = bad.dh[c.row];
    (c.field == 0 ? r.a_m : c.field == 1 ? r.alpha_rad : r.d_m) = c.value;
    const DhCheck got = check_dh_structure(bad);
    EXPECT_EQ(got.error, c.expect) << "row " << c.row << " field " << c.field;
    EXPECT_EQ(got.row, c.row);
  }
  // The lengths the structure has stay run-time values.
  Description longer = nominal();
  longer.dh[2].a_m = 0.26;
  longer.dh[3].d_m = 0.27;
  EXPECT_EQ(check_dh_structure(longer).error, DhError::kOk);
}

TEST(RobotRneaDeathTest, ModelOfABrokenStructureIsNotBuilt) {
  Description bad = nominal();
  bad.dh[1].a_m = 0.01;  // a1 != 0
  EXPECT_DEATH({ (void)make_rnea_model<double>(bad); }, "");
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
