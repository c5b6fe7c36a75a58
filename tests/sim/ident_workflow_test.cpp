// The identification workflow end to end on the Simbody plant (docs/identification.md §7):
// excitation -> lockstep data run -> processing -> WLS -> consistent parameter file, then on the
// held-out gate path: torque prediction error per joint, and the tracking of `complete` with the
// identified parameters against `complete` with the plant's true ones. The plant carries 1.5 kg,
// a known payload: the data run's controller is told so, the identification subtracts it and
// the file carries the arm alone plus the 1.5 kg as load data; the comparisons with the truth
// are of the arm. The CAD controller is left at the paper's 3 kg (wrong load data), so the
// nominal model is visibly wrong and the test can tell an identification from a copy of the
// CAD values.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "ffdrive/params/param_file.hpp"
#include "ffdrive/sim/experiment.hpp"
#include "ffdrive/sim/ident.hpp"
#include "ffdrive/sim/ident_io.hpp"
#include "ffdrive/sim/planner.hpp"
#include "ffdrive/sim/plant.hpp"
#include "ffdrive/sim/teach_points.hpp"

using namespace ffdrive;

namespace {

constexpr std::uint64_t kSeed = 2;
constexpr double kPayload_kg = 1.5;  // CAD: 3 kg

std::vector<JointVec<double>> gate_points() {
  sim::TeachPoints points;
  EXPECT_TRUE(sim::load_teach_points(sim::default_gate_points_file(), points).ok());
  std::vector<JointVec<double>> q;
  EXPECT_TRUE(sim::plan_path(points, sim::default_gate_path(), sim::PlanOptions{}, q).ok());
  return q;
}

}  // namespace

TEST(IdentWorkflow, IdentifiedModelPredictsTheGatePathAndTracksLikeTheTruth) {
  const robot::Description& cad = robot::nominal();
  const sim::BaseParams bp = sim::compute_base_params(cad);

  sim::ExcitationOptions eopt;
  eopt.iterations = 6;  // cond ~19 after a few steps (demo: 300 steps, ~10); cheap under ASan
  eopt.samples_per_period = 200;
  eopt.periods = 2;  // 10 s of data (the demo takes 15 s): keeps the ASan run bounded
  const sim::Excitation exc = sim::optimise_excitation(cad, bp, eopt);
  std::printf("excitation: %d harmonics of %.2f Hz, %d periods, cond %.1f\n", exc.harmonics,
              exc.base_frequency_Hz, exc.periods, exc.condition_number);
  ASSERT_LT(exc.condition_number, 50.0);

  sim::RunOptions ropt;
  ropt.seed = kSeed;
  ropt.payload_kg = kPayload_kg;
  std::string msg;
  const sim::IdentData data = sim::run_excitation(exc, ropt, &msg);
  ASSERT_FALSE(data.time_s.empty()) << msg;
  const sim::Samples s = sim::process(data, sim::ProcessOptions{});
  const sim::Identified id = sim::identify(bp, cad, s);
  ASSERT_EQ(id.beta.size(), bp.num_base);
  EXPECT_TRUE(id.consistency.all_ok) << id.consistency.summary;

  // Base parameters against the truth's, per parameter (printed), and the large ones asserted.
  sim::PlantConfig pc;
  pc.seed = kSeed;
  pc.payload_kg = kPayload_kg;
  const robot::Description truth = sim::perturbed_description(cad, pc);
  ASSERT_TRUE(id.payload_known);
  EXPECT_EQ(id.payload.mass_kg, kPayload_kg);
  // The table: the whole as measured (arm + 1.5 kg) against the truth's whole, and the arm.
  const Eigen::VectorXd beta_true = sim::to_base(bp, robot::standard_parameters(truth));
  const Eigen::VectorXd beta_cad = sim::to_base(bp, robot::standard_parameters(cad));
  std::printf("%s", sim::base_params_markdown(bp, id, beta_true, beta_cad).c_str());
  // Arm parts: the identified arm (payload subtracted) against the truth's arm.
  const Eigen::VectorXd beta_true_arm = sim::to_base(bp, robot::arm_parameters(truth));
  const Eigen::VectorXd beta_arm = id.beta_arm();
  int large = 0;
  double worst_rel = 0.0;
  for (Eigen::Index k = 0; k < id.beta.size(); ++k) {
    // Parameters carrying real torque (|beta| >= 0.1 in SI units: the mass and inertia groups
    // of the arm, friction of every joint) must be within 15 % of the truth. The Stribeck
    // excesses FS are left out: the plant's friction shape (exp/tanh) is not the firmware's
    // (rational/algebraic), so FS absorbs the shape difference (docs/identification.md).
    const int col = bp.base_columns[static_cast<std::size_t>(k)];
    if (std::abs(beta_true_arm(k)) >= 0.1 && col % robot::kParamsPerJoint != robot::kFS) {
      ++large;
      const double rel = std::abs(beta_arm(k) - beta_true_arm(k)) / std::abs(beta_true_arm(k));
      worst_rel = std::max(worst_rel, rel);
      EXPECT_LT(rel, 0.15) << "beta" << k + 1 << " (arm)";
    }
  }
  std::printf("arm parts: %d base parameters with |beta| >= 0.1, worst error %.1f %%\n", large,
              100.0 * worst_rel);
  EXPECT_GE(large, 15);

  // The file the firmware loads carries these parameters.
  params::ParamSet set =
      params::ParamSet::from(params::identity_of(cad), id.pi, params::kFlagIdentified);
  std::uint8_t buf[params::kFileSize];
  ASSERT_EQ(params::write_param_file(set, buf, sizeof buf), params::kFileSize);
  params::ParamSet loaded;
  ASSERT_EQ(params::parse_param_file(buf, sizeof buf, params::identity_of(cad), loaded),
            params::ParamError::kOk);
  // The arm alone (link 6 without the 1.5 kg) and the payload beside it.
  EXPECT_FALSE(loaded.payload_lumped);
  EXPECT_EQ(loaded.payload.mass_kg, kPayload_kg);
  EXPECT_LT(loaded.arm_params()(5 * robot::kParamsPerJoint + robot::kM), 1.0);
  const robot::StdParams pi_id = loaded.std_params();

  // Held-out gate path, measured like the excitation (other noise), 20 Hz filter (docs).
  const std::vector<JointVec<double>> gate = gate_points();
  sim::RunOptions vopt = ropt;
  vopt.noise_seed ^= 0xA5A5ull;
  const sim::IdentData vdata = sim::run_points(gate, vopt, &msg);
  ASSERT_FALSE(vdata.time_s.empty()) << msg;
  sim::ProcessOptions vproc;
  vproc.cutoff_Hz = 20.0;
  const sim::Samples vs = sim::process(vdata, vproc);
  const sim::TorqueCheck c = sim::predict_torque(cad, pi_id, vs, JointVec<double>::Zero());
  const sim::TorqueCheck c_cad =
      sim::predict_torque(cad, robot::standard_parameters(cad), vs, JointVec<double>::Zero());
  const JointVec<double> lim = sim::rel_rms_limits();
  for (Eigen::Index j = 0; j < 6; ++j) {
    std::printf(
        "gate J%ld: rel RMS torque error identified %.2f %% (CAD %.2f %%), limit %.0f %%, "
        "peak %.1f N·m\n",
        static_cast<long>(j + 1), 100 * c.rel_rms_error(j), 100 * c_cad.rel_rms_error(j),
        100 * lim(j), c.peak_measured_Nm(j));
    EXPECT_LE(c.rel_rms_error(j), lim(j)) << "J" << j + 1;
  }

  // Tracking: share of the improvement over gravity that complete with the truth reaches. The
  // nominal runs (gravity, complete with CAD) keep the default load data, the paper's 3 kg.
  sim::ExperimentConfig cfg;
  cfg.plant = pc;
  auto run = [&](control::Method m, const robot::ModelParams* model) {
    sim::ExperimentConfig c2 = cfg;
    c2.method = m;
    if (model != nullptr) {
      c2.use_arm_params = true;
      c2.arm_params = model->arm;
      c2.controller_payload = model->payload;
    }
    const sim::ExperimentResult r = sim::run_experiment(gate, c2);
    EXPECT_TRUE(r.completed) << r.message;
    return sim::compute_metrics(r.log);
  };
  const robot::ModelParams model_id = loaded.model_params();
  const robot::ModelParams model_true{robot::arm_parameters(truth), robot::payload_of(truth),
                                      false};
  const sim::MethodMetrics g = run(control::Method::kGravity, nullptr);
  const sim::MethodMetrics cn = run(control::Method::kComplete, nullptr);
  const sim::MethodMetrics ci = run(control::Method::kComplete, &model_id);
  const sim::MethodMetrics ct = run(control::Method::kComplete, &model_true);
  std::printf("%s", sim::model_comparison_markdown(
                        g, {{"nominal (CAD)", cn}, {"identified", ci}, {"plant truth", ct}})
                        .c_str());
  const double share_max = sim::improvement_share(
      sim::sum_max_error_rad(g), sim::sum_max_error_rad(ci), sim::sum_max_error_rad(ct));
  const double share_rms = sim::improvement_share(
      sim::sum_rms_error_rad(g), sim::sum_rms_error_rad(ci), sim::sum_rms_error_rad(ct));
  const double share_cad = sim::improvement_share(
      sim::sum_max_error_rad(g), sim::sum_max_error_rad(cn), sim::sum_max_error_rad(ct));
  std::printf("improvement share: identified %.1f %% (max), %.1f %% (RMS); CAD %.1f %%\n",
              100 * share_max, 100 * share_rms, 100 * share_cad);
  EXPECT_GE(share_max, 0.90);
  EXPECT_GE(share_rms, 0.90);
  // The identified model must do better than the CAD one here (payload off by 1.5 kg).
  EXPECT_GT(share_max, share_cad);
}
