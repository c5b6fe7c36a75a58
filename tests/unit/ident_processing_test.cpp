// Identification pieces without the plant (sim/ident.hpp): the excitation's constraints, the
// zero-phase filter, WLS recovery of known base parameters from synthetic torques, the
// physical-consistency check and the consistent fit, the file formats.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <random>
#include <string>

#include "ffdrive/sim/ident.hpp"
#include "ffdrive/sim/ident_io.hpp"
#include "ffdrive/sim/plant.hpp"

using namespace ffdrive;

namespace {

constexpr double kPi = 3.14159265358979323846;

const sim::BaseParams& bp() {
  static const sim::BaseParams b = sim::compute_base_params(robot::nominal());
  return b;
}

// Computed once for every test: cheap enough for the ASan build (the demo runs 300 steps).
const sim::Excitation& small_excitation() {
  static const sim::Excitation e = [] {
    sim::ExcitationOptions opt;
    opt.iterations = 6;
    opt.samples_per_period = 150;
    return sim::optimise_excitation(robot::nominal(), bp(), opt);
  }();
  return e;
}

}  // namespace

TEST(IdentExcitation, StartsAndEndsAtRestInsideTheLimits) {
  const sim::Excitation& e = small_excitation();
  const robot::Description& d = robot::nominal();
  JointVec<double> q, qd, qdd;
  for (double t : {0.0, e.period_s(), e.duration_s()}) {
    e.eval(t, q, qd, qdd);
    EXPECT_LT(qd.cwiseAbs().maxCoeff(), 1e-9) << t;
    EXPECT_LT(qdd.cwiseAbs().maxCoeff(), 1e-9) << t;
  }
  const sim::ExcitationPeaks p = sim::excitation_peaks(e, d);
  sim::ExcitationOptions opt;
  for (Eigen::Index j = 0; j < 6; ++j) {
    EXPECT_GE(p.q_min_rad(j), d.q_min_rad(j)) << j;
    EXPECT_LE(p.q_max_rad(j), d.q_max_rad(j)) << j;
    EXPECT_LE(p.qd_abs_max_rad_s(j), opt.velocity_fraction * d.qd_max_rad_s(j) * (1 + 1e-9));
    EXPECT_LE(p.qdd_abs_max_rad_s2(j),
              opt.acceleration_fraction * d.qdd_max_rad_s2(j) * (1 + 1e-9));
    EXPECT_LE(
        p.tau_abs_max_Nm(j),
        opt.torque_fraction * d.drives[static_cast<std::size_t>(j)].peak_joint_torque_Nm() * 1.02);
    EXPECT_GT(p.qd_abs_max_rad_s(j), 0.3) << "joint " << j + 1 << " barely moves";
  }
  EXPECT_TRUE(std::isfinite(e.condition_number));
  EXPECT_LE(e.condition_number, e.initial_condition_number);
  EXPECT_LT(e.condition_number, 100.0);
  std::printf("excitation: cond %.1f (start %.1f) after 6 iterations\n", e.condition_number,
              e.initial_condition_number);
  // Analytic derivatives against central differences.
  const double h = 1e-5;
  JointVec<double> qp, qm, tmp1, tmp2;
  e.eval(1.234, q, qd, qdd);
  e.eval(1.234 + h, qp, tmp1, tmp2);
  e.eval(1.234 - h, qm, tmp1, tmp2);
  EXPECT_LT(((qp - qm) / (2 * h) - qd).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT(((qp - 2 * q + qm) / (h * h) - qdd).cwiseAbs().maxCoeff(), 1e-2);
  const auto pts = e.joint_points();
  EXPECT_EQ(pts.size(), static_cast<std::size_t>(std::llround(e.duration_s() / 1e-3)) + 1);
}

TEST(IdentExcitation, FileRoundTripAndRefusals) {
  const sim::Excitation& e = small_excitation();
  const std::string dir = (std::filesystem::temp_directory_path() / "ffdrive_exc_test").string();
  std::filesystem::create_directories(dir);
  std::string err;
  ASSERT_TRUE(sim::write_excitation(dir + "/e.csv", e, &err)) << err;
  sim::Excitation r;
  ASSERT_TRUE(sim::read_excitation(dir + "/e.csv", r, &err)) << err;
  EXPECT_EQ(r.harmonics, e.harmonics);
  EXPECT_EQ((r.a - e.a).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((r.b - e.b).cwiseAbs().maxCoeff(), 0.0);
  EXPECT_EQ((r.q0_rad - e.q0_rad).cwiseAbs().maxCoeff(), 0.0);
  sim::write_text(dir + "/bad.csv", "# ffdrive excitation v1\nharmonics,x\n", &err);
  EXPECT_FALSE(sim::read_excitation(dir + "/bad.csv", r, &err));
  EXPECT_NE(err.find("bad.csv:2"), std::string::npos) << err;
  sim::write_text(dir + "/other.csv", "time_s,q1\n", &err);
  EXPECT_FALSE(sim::read_excitation(dir + "/other.csv", r, &err));
  EXPECT_NE(err.find("not an ffdrive excitation file"), std::string::npos) << err;
  sim::IdentData data;
  EXPECT_FALSE(sim::read_ident_data(dir + "/other.csv", data, &err));
  EXPECT_NE(err.find("header"), std::string::npos) << err;
  std::filesystem::remove_all(dir);
}

TEST(IdentProcessing, ZeroPhaseFilterKeepsThePassbandInPhase) {
  // 1 Hz sine through the 10 Hz forward-backward filter: no delay, gain ~1; 100 Hz removed.
  const double fs = 1000.0;
  std::vector<double> x(4000), y100(4000);
  for (std::size_t i = 0; i < x.size(); ++i) {
    const double t = static_cast<double>(i) / fs;
    x[i] = std::sin(2 * kPi * t);
    y100[i] = std::sin(2 * kPi * 100 * t);
  }
  const auto y = sim::filtfilt(x, 10.0, fs);
  const auto z = sim::filtfilt(y100, 10.0, fs);
  double err = 0.0, hf = 0.0;
  for (std::size_t i = 1000; i < 3000; ++i) {
    err = std::max(err, std::abs(y[i] - x[i]));
    hf = std::max(hf, std::abs(z[i]));
  }
  EXPECT_LT(err, 2e-3);   // |H(1 Hz)|² = 1/(1 + 0.1⁴): 1e-4 gain error, zero phase
  EXPECT_LT(hf, 1.5e-4);  // |H(100 Hz)|² ≈ 1e-4
}

TEST(IdentLeastSquares, RecoversKnownBaseParametersFromSyntheticTorque) {
  // Rigid synthetic data: torque = Y(q, qd, qdd) pi_true + offset + noise on the excitation.
  const robot::Description& d = robot::nominal();
  sim::PlantConfig pc;
  pc.seed = 3;
  const robot::StdParams pi_true = robot::standard_parameters(sim::perturbed_description(d, pc));
  const sim::Excitation& e = small_excitation();
  const robot::RneaModel<double> model = robot::make_rnea_model<double>(d, pi_true);
  robot::RneaData<double> data;
  sim::Samples s;
  std::mt19937_64 gen(5);
  std::normal_distribution<double> noise(0.0, 0.02);
  const JointVec<double> offset =
      (JointVec<double>() << 0.1, -0.2, 0.05, 0.0, 0.02, -0.01).finished();
  JointVec<double> q, qd, qdd;
  for (int i = 0; i < 700; ++i) {  // 50 Hz over 14 s (4200 equations for 64 unknowns)
    e.eval(0.02 * i, q, qd, qdd);
    JointVec<double> tau = robot::inverse_dynamics(model, data, q, qd, qdd) + offset;
    for (Eigen::Index j = 0; j < 6; ++j)
      tau(j) += noise(gen);
    s.time_s.push_back(0.02 * i);
    s.q.push_back(q);
    s.qd.push_back(qd);
    s.qdd.push_back(qdd);
    s.q_motor.push_back(q);
    s.qd_motor.push_back(qd);
    s.qdd_motor.push_back(qdd);
    s.tau.push_back(tau);
  }
  const sim::Identified id = sim::identify(bp(), d, s);
  const Eigen::VectorXd beta_true = sim::to_base(bp(), pi_true);
  ASSERT_EQ(id.beta.size(), beta_true.size());
  // Every estimate within 5 sigma of the truth, sigma from the residual (white, unbiased data).
  int outside = 0;
  for (Eigen::Index k = 0; k < id.beta.size(); ++k) {
    if (std::abs(id.beta(k) - beta_true(k)) > 5.0 * id.beta_std(k) + 1e-9)
      ++outside;
  }
  EXPECT_EQ(outside, 0);
  EXPECT_LT((id.offset_Nm - offset).cwiseAbs().maxCoeff(), 0.02);
  EXPECT_LT(id.residual_rms_Nm.maxCoeff(), 0.03);  // the 0.02 N·m noise, nothing else
  // The file's standard vector reproduces the identified (or the consistent) beta.
  EXPECT_TRUE(id.consistency.all_ok) << id.consistency.summary;
  EXPECT_FALSE(id.payload_known);  // no payload given: the whole model, lumped
  EXPECT_TRUE(id.pi.payload_lumped);
  const Eigen::VectorXd beta_pi = sim::to_base(bp(), id.pi.model());
  const Eigen::VectorXd& target = id.consistent_used ? id.consistent.beta : id.beta;
  EXPECT_LT((beta_pi - target).cwiseAbs().maxCoeff(), 1e-9);
  const sim::TorqueCheck c = sim::predict_torque(d, id.pi, s, id.offset_Nm);
  for (Eigen::Index j = 0; j < 6; ++j)
    EXPECT_LT(c.rel_rms_error(j), 0.02) << j;
}

// A known payload is subtracted: the same synthetic run of the arm carrying 3 kg, identified
// with the payload known, gives the ARM's base parameters (within 5 sigma of the truth's arm),
// a physical arm with a light link 6, and the payload as the file's load data.
TEST(IdentLeastSquares, KnownPayloadIsSubtractedAndTheArmRecovered) {
  const robot::Description& d = robot::nominal();
  sim::PlantConfig pc;
  pc.seed = 4;
  pc.payload_kg = 3.0;
  const robot::Description truth = sim::perturbed_description(d, pc);
  const robot::Payload payload = robot::payload_of(truth);
  ASSERT_EQ(payload.mass_kg, 3.0);
  const robot::StdParams arm_true = robot::arm_parameters(truth);
  const robot::RneaModel<double> model =
      robot::make_rnea_model<double>(d, robot::with_payload(arm_true, payload));
  robot::RneaData<double> data;
  sim::Samples s;
  s.payload_known = true;
  s.payload = payload;
  std::mt19937_64 gen(6);
  std::normal_distribution<double> noise(0.0, 0.02);
  const sim::Excitation& e = small_excitation();
  JointVec<double> q, qd, qdd;
  for (int i = 0; i < 700; ++i) {
    e.eval(0.02 * i, q, qd, qdd);
    JointVec<double> tau = robot::inverse_dynamics(model, data, q, qd, qdd);
    for (Eigen::Index j = 0; j < 6; ++j)
      tau(j) += noise(gen);
    s.time_s.push_back(0.02 * i);
    s.q.push_back(q);
    s.qd.push_back(qd);
    s.qdd.push_back(qdd);
    s.q_motor.push_back(q);
    s.qd_motor.push_back(qd);
    s.qdd_motor.push_back(qdd);
    s.tau.push_back(tau);
  }
  const sim::Identified id = sim::identify(bp(), d, s);
  ASSERT_TRUE(id.payload_known);
  // What was measured is the whole (arm + 3 kg); the arm is that minus the payload, exactly.
  const Eigen::VectorXd beta_arm_true = sim::to_base(bp(), arm_true);
  const Eigen::VectorXd beta_whole_true = sim::to_base(bp(), robot::standard_parameters(truth));
  EXPECT_LT((id.beta_payload - (beta_whole_true - beta_arm_true)).cwiseAbs().maxCoeff(), 1e-12);
  int outside = 0, outside_whole = 0;
  for (Eigen::Index k = 0; k < id.beta.size(); ++k) {
    outside += std::abs(id.beta_arm()(k) - beta_arm_true(k)) > 5.0 * id.beta_std(k) + 1e-9;
    outside_whole += std::abs(id.beta(k) - beta_whole_true(k)) > 5.0 * id.beta_std(k) + 1e-9;
  }
  EXPECT_EQ(outside, 0);
  EXPECT_EQ(outside_whole, 0);
  // The file's parameters: a physical arm whose base parameters are the arm's, and the payload.
  EXPECT_FALSE(id.pi.payload_lumped);
  EXPECT_EQ(id.pi.payload.mass_kg, 3.0);
  EXPECT_TRUE(id.consistency.all_ok) << id.consistency.summary;
  const double m6 = id.pi.arm(5 * robot::kParamsPerJoint + robot::kM);
  EXPECT_GT(m6, 0.0);
  EXPECT_LT(m6, 1.0);  // the flange alone (0.2 kg nominal), not the 3.2 kg of the whole
  const Eigen::VectorXd& target = id.consistent_used ? id.consistent.beta : id.beta_arm();
  EXPECT_LT((sim::to_base(bp(), id.pi.arm) - target).cwiseAbs().maxCoeff(), 1e-9);
  // The model it gives (arm + payload) predicts the measured torque.
  const sim::TorqueCheck c = sim::predict_torque(d, id.pi, s, id.offset_Nm);
  for (Eigen::Index j = 0; j < 6; ++j)
    EXPECT_LT(c.rel_rms_error(j), 0.02) << j;
}

// The data file carries the run's payload; identify reads it back from there.
TEST(IdentData, FileCarriesTheRunsPayload) {
  const std::string dir = (std::filesystem::temp_directory_path() / "ffdrive_data_test").string();
  std::filesystem::create_directories(dir);
  sim::IdentData d;
  d.payload_known = true;
  d.payload = robot::scaled_payload(robot::nominal(), 1.5);
  d.payload.inertia_com_kgm2(0, 1) = d.payload.inertia_com_kgm2(1, 0) = 1e-4;
  for (int i = 0; i < 200; ++i) {
    d.time_s.push_back(1e-3 * i);
    d.q_rad.push_back(JointVec<double>::Constant(0.001 * i));
    d.tau_Nm.push_back(JointVec<double>::Constant(-0.5 * i));
  }
  std::string err;
  ASSERT_TRUE(sim::write_ident_data(dir + "/d.csv", d, &err)) << err;
  sim::IdentData r;
  ASSERT_TRUE(sim::read_ident_data(dir + "/d.csv", r, &err)) << err;
  EXPECT_TRUE(r.payload_known);
  EXPECT_EQ(r.payload.mass_kg, 1.5);
  EXPECT_EQ(r.payload.com_m, d.payload.com_m);
  EXPECT_EQ(r.payload.inertia_com_kgm2, d.payload.inertia_com_kgm2);
  EXPECT_EQ(r.time_s.size(), 200u);
  // Without the line (an older file): unknown, nothing subtracted later.
  d.payload_known = false;
  ASSERT_TRUE(sim::write_ident_data(dir + "/old.csv", d, &err)) << err;
  ASSERT_TRUE(sim::read_ident_data(dir + "/old.csv", r, &err)) << err;
  EXPECT_FALSE(r.payload_known);
  // A payload line that breaks a rule is refused with the file and line.
  sim::write_text(dir + "/bad.csv",
                  "# payload mass_kg com_m inertia_com_kgm2,12,0,0,0.085,0,0,0,0,0,0\n"
                  "time_s,q1_rad,q2_rad,q3_rad,q4_rad,q5_rad,q6_rad,tau1_Nm,tau2_Nm,tau3_Nm,"
                  "tau4_Nm,tau5_Nm,tau6_Nm\n",
                  &err);
  EXPECT_FALSE(sim::read_ident_data(dir + "/bad.csv", r, &err));
  EXPECT_NE(err.find("bad.csv:1: payload mass"), std::string::npos) << err;
  std::filesystem::remove_all(dir);
}

TEST(IdentConsistency, FlagsNonPhysicalSetsAndTheFitRepairsThem) {
  const robot::StdParams cad = robot::standard_parameters(robot::nominal());
  EXPECT_TRUE(sim::check_consistency(cad).all_ok);
  robot::StdParams bad = cad;
  bad(1 * robot::kParamsPerJoint + robot::kM) = -0.5;   // link 2 negative mass
  bad(4 * robot::kParamsPerJoint + robot::kXZ) = 0.01;  // link 5 inertia not PD
  bad(2 * robot::kParamsPerJoint + robot::kFV) = -0.1;  // drive 3 negative viscous friction
  const sim::Consistency c = sim::check_consistency(bad);
  EXPECT_FALSE(c.all_ok);
  EXPECT_FALSE(c.links[1].ok);
  EXPECT_FALSE(c.links[4].ok);
  EXPECT_TRUE(c.links[0].ok);
  EXPECT_FALSE(c.drive_ok[2]);
  EXPECT_NE(c.summary.find("link2"), std::string::npos);
  EXPECT_NE(c.summary.find("link5"), std::string::npos);
  EXPECT_NE(c.summary.find("drive3"), std::string::npos);
  // A beta pushed off the physical set: the consistent fit finds a physical pi near it.
  Eigen::VectorXd beta = sim::to_base(bp(), cad);
  beta(3) += 2e-3;  // XZ5, beyond what link 5's tiny inertia allows
  const Eigen::MatrixXd info = Eigen::MatrixXd::Identity(beta.size(), beta.size()) * 1e6;
  const sim::ConsistentFit fit = sim::consistent_fit(bp(), beta, info, cad);
  EXPECT_TRUE(sim::check_consistency(fit.pi).all_ok);
  EXPECT_LT((fit.beta - sim::to_base(bp(), fit.pi)).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_FALSE(sim::check_consistency(sim::consistent_completion(bp(), beta, cad)).all_ok);
}
