// ffdrive-ident: dynamic parameter identification of the simulated arm, from the excitation
// trajectory to the parameter file the firmware loads (docs/identification.md).
//
//   ffdrive-ident excite   --out EXC.csv               optimised Fourier excitation
//   ffdrive-ident run      --excitation EXC.csv --out DATA.csv     data run on the plant
//                          [--can IF]   ... over SocketCAN, with ffdrive-plant as the drive
//   ffdrive-ident identify --data DATA.csv --out DIR   WLS -> DIR/params.ffp, reports
//   ffdrive-ident validate --params FILE --out DIR     held-out gate path -> DIR/validation.json
//   ffdrive-ident header   --params FILE --out FILE.hpp   the target build's compiled-in file
//   ffdrive-ident all      --out DIR                   all of the above in DIR
// Each sub-command has its own --help; every input is read before an output is written.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "ffdrive/sim/base_params.hpp"
#include "ffdrive/sim/cli.hpp"
#include "ffdrive/sim/experiment.hpp"
#include "ffdrive/sim/ident.hpp"
#include "ffdrive/sim/ident_io.hpp"
#include "ffdrive/sim/planner.hpp"
#include "ffdrive/sim/plant.hpp"
#include "ffdrive/sim/teach_points.hpp"

using namespace ffdrive;
namespace cli = ffdrive::sim::cli;

namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

const char* const kProgram = "ffdrive-ident";

int fail(const std::string& msg) {
  return cli::fail(kProgram, msg);
}

// The options of each sub-command (defaults as shown in its --help).
struct ExciteArgs {
  std::string out;
  sim::ExcitationOptions opt;
};

struct RunArgs {
  std::string excitation, out, method = "complete", can;
  sim::RunOptions opt;
  bool quiet = false;
};

struct IdentifyArgs {
  std::string data, out, excitation;
  sim::ProcessOptions popt;
  std::uint64_t truth_seed = 1;
  bool has_truth_seed = false;
  double payload_kg = 3.0;
};

struct ValidateArgs {
  std::string params, out;
  std::uint64_t seed = 1;
  double payload_kg = 3.0;
  sim::ProcessOptions popt;
  bool no_tracking = false;
  ValidateArgs() {
    // The gate path's jerk phases last ~20 ms: its torque has content to ~25 Hz, so the
    // held-out comparison filters at 20 Hz (the excitation, <= 1 Hz, is identified at 10 Hz).
    popt.cutoff_Hz = 20.0;
  }
};

struct HeaderArgs {
  std::string params, out;
};

struct AllArgs {
  std::string out;
  std::uint64_t seed = 1;
  int iterations = sim::ExcitationOptions{}.iterations;
  bool quiet = false, no_tracking = false;
};

bool make_dir(const std::string& dir, std::string& err) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) {
    err = "cannot create " + dir + ": " + ec.message();
    return false;
  }
  return true;
}

const sim::BaseParams& base_params() {
  static const sim::BaseParams bp = sim::compute_base_params(robot::nominal());
  return bp;
}

robot::Description plant_truth(std::uint64_t seed, double payload_kg) {
  sim::PlantConfig pc;
  pc.seed = seed;
  pc.payload_kg = payload_kg;
  return sim::perturbed_description(robot::nominal(), pc);
}

// --- excite -----------------------------------------------------------------------------------

int cmd_excite(const ExciteArgs& a) {
  const sim::ExcitationOptions& opt = a.opt;
  std::printf("ffdrive-ident excite: %d harmonics of %.3g Hz, %d periods, %d iterations\n",
              opt.harmonics, opt.base_frequency_Hz, opt.periods, opt.iterations);
  const sim::Excitation e = sim::optimise_excitation(robot::nominal(), base_params(), opt);
  if (!std::isfinite(e.condition_number))
    return fail("no excitation with a full-rank base regressor found");
  const sim::ExcitationPeaks p = sim::excitation_peaks(e, robot::nominal());
  std::printf("  condition number %.1f (start %.1f), %.1f s\n", e.condition_number,
              e.initial_condition_number, e.duration_s());
  for (Eigen::Index j = 0; j < 6; ++j) {
    std::printf(
        "  J%ld q [%7.1f, %7.1f] deg  |qd| %5.2f rad/s  |qdd| %6.1f rad/s²  |tau| %6.1f "
        "N·m\n",
        static_cast<long>(j + 1), p.q_min_rad(j) * kRadToDeg, p.q_max_rad(j) * kRadToDeg,
        p.qd_abs_max_rad_s(j), p.qdd_abs_max_rad_s2(j), p.tau_abs_max_Nm(j));
  }
  std::string err;
  if (!sim::write_excitation(a.out, e, &err))
    return fail(err);
  std::printf("  wrote %s\n", a.out.c_str());
  return 0;
}

// --- run --------------------------------------------------------------------------------------

int cmd_run(const RunArgs& a) {
  std::string err;
  sim::Excitation e;
  if (!sim::read_excitation(a.excitation, e, &err))
    return fail(err);
  sim::RunOptions opt = a.opt;
  const std::string& m = a.method;
  opt.method = m == "gravity" ? control::Method::kGravity : control::Method::kComplete;
  opt.progress = !a.quiet;
  sim::IdentData d;
  if (!a.can.empty()) {
    const std::string& ifname = a.can;
    // The drive program owns the plant: its --seed sets the truth, ours only the noise here.
    std::printf(
        "ffdrive-ident run: %.1f s excitation over %s (lockstep, %s, nominal model; noise seed "
        "%llu)\n",
        e.duration_s(), ifname.c_str(), m.c_str(), static_cast<unsigned long long>(opt.seed));
    sim::CanRunReport rep;
    d = sim::run_points_over_can(ifname, e.joint_points(), opt, &err, &rep);
    if (d.time_s.empty())
      return fail("data run over " + ifname + " failed: " + err);
    std::printf(
        "  %u ticks, torque actual in %u, %u frames refused, %u stale; SYNC to answer %.0f us "
        "mean, %.0f us max\n",
        rep.ticks, rep.torque_frames, rep.rejected, rep.stale, rep.rtt_mean_us, rep.rtt_max_us);
  } else {
    std::printf(
        "ffdrive-ident run: %.1f s excitation on the plant (seed %llu, %s, nominal model)\n",
        e.duration_s(), static_cast<unsigned long long>(opt.seed), m.c_str());
    d = sim::run_excitation(e, opt, &err);
    if (d.time_s.empty())
      return fail("data run failed: " + err);
  }
  if (!sim::write_ident_data(a.out, d, &err))
    return fail(err);
  std::printf("  %zu samples at 1 kHz -> %s\n", d.time_s.size(), a.out.c_str());
  return 0;
}

// --- identify ---------------------------------------------------------------------------------

int cmd_identify(const IdentifyArgs& a) {
  std::string err;
  const sim::ProcessOptions& popt = a.popt;
  sim::IdentData d;
  if (!sim::read_ident_data(a.data, d, &err))
    return fail(err);
  double exc_cond = std::nan("");
  if (!a.excitation.empty()) {
    sim::Excitation e;
    if (!sim::read_excitation(a.excitation, e, &err))
      return fail(err);
    exc_cond = e.condition_number;
  }
  const std::string& dir = a.out;
  if (!make_dir(dir, err))
    return fail(err);
  const sim::BaseParams& bp = base_params();
  const sim::Samples s = sim::process(d, popt);
  const sim::Identified id = sim::identify(bp, robot::nominal(), s);
  if (id.beta.size() != bp.num_base)
    return fail("too few samples to identify " + std::to_string(bp.num_base) + " parameters");
  const sim::TorqueCheck fit = sim::predict_torque(robot::nominal(), id.pi, s, id.offset_Nm);
  const sim::TorqueCheck fit_free = sim::predict_torque(
      robot::nominal(),
      sim::consistent_completion(bp, id.beta, robot::standard_parameters(robot::nominal())), s,
      id.offset_Nm);
  Eigen::VectorXd beta_truth;
  if (a.has_truth_seed) {
    beta_truth =
        sim::to_base(bp, robot::standard_parameters(plant_truth(a.truth_seed, a.payload_kg)));
  }
  const Eigen::VectorXd beta_nominal =
      sim::to_base(bp, robot::standard_parameters(robot::nominal()));

  const params::ParamSet set =
      params::ParamSet::from(params::identity_of(robot::nominal()), id.pi, params::kFlagIdentified);
  // The firmware's loader would refuse an implausible set (docs/identification.md §6): never
  // write one. The consistent fit keeps links, armature, Coulomb and viscous physical by
  // construction; the breakaway excess FS is free, so FC + FS < 0 is the one rule data can break.
  params::ParamDetail why;
  if (params::plausibility(set, &why) != params::ParamError::kOk) {
    char text[256];
    params::describe(why, text, sizeof text);
    return fail(std::string("identified parameters not written (the loader would refuse them): ") +
                text);
  }
  if (!sim::save_param_file(dir + "/params.ffp", set, &err))
    return fail(err);
  if (!sim::write_text(dir + "/identification.json",
                       sim::identification_json(bp, id, beta_truth, beta_nominal, exc_cond), &err))
    return fail(err);
  std::string md = "# Identification\n\n";
  char buf[2048];
  std::snprintf(buf, sizeof buf,
                "- Data: `%s`, %zu samples at 1 kHz, zero-phase low-pass %.1f Hz, decimated by %d "
                "-> %d equations for %d base parameters + 6 offsets\n"
                "- Condition number: excitation %.1f, data (weighted, column-scaled) %.1f\n"
                "- Residual RMS per joint (N·m): %.3f %.3f %.3f %.3f %.3f %.3f; fit rel. RMS "
                "(of peak): %.2f %.2f %.2f %.2f %.2f %.2f %%\n"
                "- Offsets (N·m): %.3f %.3f %.3f %.3f %.3f %.3f\n"
                "- Unconstrained WLS estimate β̂, completed nearest the CAD values: %s; fit rel. "
                "RMS %.2f %.2f %.2f %.2f %.2f %.2f %%\n"
                "- Physically consistent fit (pseudo-inertias L·Lᵀ, LM on (β − β̂)ᵀF(β − β̂)): "
                "χ² increase %.1f over %d parameters, %d iterations\n"
                "- Written to params.ffp: %s; %s\n\n",
                std::filesystem::path(a.data).filename().c_str(), d.time_s.size(), popt.cutoff_Hz,
                popt.decimation, id.rows, bp.num_base, exc_cond, id.condition_number,
                id.residual_rms_Nm(0), id.residual_rms_Nm(1), id.residual_rms_Nm(2),
                id.residual_rms_Nm(3), id.residual_rms_Nm(4), id.residual_rms_Nm(5),
                100 * fit.rel_rms_error(0), 100 * fit.rel_rms_error(1), 100 * fit.rel_rms_error(2),
                100 * fit.rel_rms_error(3), 100 * fit.rel_rms_error(4), 100 * fit.rel_rms_error(5),
                id.offset_Nm(0), id.offset_Nm(1), id.offset_Nm(2), id.offset_Nm(3), id.offset_Nm(4),
                id.offset_Nm(5), id.unconstrained.summary.c_str(), 100 * fit_free.rel_rms_error(0),
                100 * fit_free.rel_rms_error(1), 100 * fit_free.rel_rms_error(2),
                100 * fit_free.rel_rms_error(3), 100 * fit_free.rel_rms_error(4),
                100 * fit_free.rel_rms_error(5), id.consistent.chi2_increase, bp.num_base,
                id.consistent.iterations,
                id.consistent_used ? "the consistent fit" : "the unconstrained completion",
                id.consistency.summary.c_str());
  md += buf;
  md += "## Base parameters\n\n";
  md +=
      "Identified = unconstrained WLS β̂ with its standard deviation σ (from the weighted "
      "residual); the consistent fit's β is in identification.json.\n\n";
  md += sim::base_params_markdown(bp, id, beta_truth, beta_nominal);
  md +=
      "\nFriction parameters are fitted with the firmware's friction shape (rational Stribeck, "
      "algebraic sign), the plant uses exp/tanh: FC/FS differ from the plant's values by "
      "design (docs/identification.md).\n\n## Physical consistency per link\n\n"
      "| link | mass (kg) | min eig of pseudo-inertia | link ok | drive ok |\n"
      "|---|---|---|---|---|\n";
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto& l = id.consistency.links[j];
    std::snprintf(buf, sizeof buf, "| %zu | %.4f | %.3g | %s | %s |\n", j + 1, l.mass_kg,
                  l.min_pseudo_inertia_eig, l.ok ? "yes" : "NO",
                  id.consistency.drive_ok[j] ? "yes" : "NO");
    md += buf;
  }
  if (!sim::write_text(dir + "/identification.md", md, &err))
    return fail(err);
  std::printf("ffdrive-ident identify: %d base parameters from %d equations, cond %.1f\n",
              bp.num_base, id.rows, id.condition_number);
  std::printf("  fit rel RMS %%: %.2f %.2f %.2f %.2f %.2f %.2f; %s\n", 100 * fit.rel_rms_error(0),
              100 * fit.rel_rms_error(1), 100 * fit.rel_rms_error(2), 100 * fit.rel_rms_error(3),
              100 * fit.rel_rms_error(4), 100 * fit.rel_rms_error(5),
              id.consistency.summary.c_str());
  std::printf("  wrote %s/{params.ffp,identification.json,identification.md}\n", dir.c_str());
  return 0;
}

// --- validate ---------------------------------------------------------------------------------

bool gate_points(std::vector<JointVec<double>>& q, std::string& err) {
  sim::TeachPoints points;
  if (const sim::TeachError e = sim::load_teach_points(sim::default_gate_points_file(), points);
      !e.ok()) {
    err = e.what();
    return false;
  }
  const sim::PlanResult plan =
      sim::plan_path(points, sim::default_gate_path(), sim::PlanOptions{}, q);
  if (!plan.ok()) {
    err = "gate plan refused: " + plan.message;
    return false;
  }
  return true;
}

int cmd_validate(const ValidateArgs& a) {
  std::string err;
  const sim::ProcessOptions& popt = a.popt;
  const double payload = a.payload_kg;
  params::ParamSet set;
  if (!sim::load_param_file(a.params, params::identity_of(robot::nominal()), set, &err))
    return fail(err);
  std::vector<JointVec<double>> q;
  if (!gate_points(q, err))
    return fail(err);
  const std::string& dir = a.out;
  if (!make_dir(dir, err))
    return fail(err);
  const std::uint64_t useed = a.seed;
  // Held-out data: the gate path (never used for the fit), tracked by complete with the nominal
  // model, measured like the excitation run, processed the same way.
  sim::RunOptions ropt;
  ropt.seed = useed;
  ropt.payload_kg = payload;
  ropt.noise_seed ^= 0xA5A5ull;  // other noise than the identification run
  const sim::IdentData d = sim::run_points(q, ropt, &err);
  if (d.time_s.empty())
    return fail("gate run failed: " + err);
  const sim::Samples s = sim::process(d, popt);
  // The validation run's payload is known (load data): the identified arm carries it, whatever
  // payload the file was identified with. A format-1 file has its payload lumped in: as it is.
  const robot::Payload told = sim::payload_from_mass(payload);
  const robot::StdParams pi_id =
      set.payload_lumped ? set.std_params() : robot::with_payload(set.arm_params(), told);
  const sim::TorqueCheck c =
      sim::predict_torque(robot::nominal(), pi_id, s, JointVec<double>::Zero());
  {
    // Per-sample measured vs predicted torque, for plots and diagnosis.
    std::FILE* f = std::fopen((dir + "/validation_torque.csv").c_str(), "w");
    if (f == nullptr)
      return fail("cannot write " + dir + "/validation_torque.csv");
    std::fprintf(f, "time_s");
    for (int j = 1; j <= 6; ++j)
      std::fprintf(f, ",tau%d_measured_Nm,tau%d_predicted_Nm", j, j);
    std::fprintf(f, "\n");
    const robot::RneaModel<double> model = robot::make_rnea_model<double>(robot::nominal());
    robot::RneaData<double> data;
    robot::Regressor<double> y;
    for (std::size_t i = 0; i < s.q.size(); ++i) {
      sim::sample_regressor(model, data, s, i, y);
      const JointVec<double> tau = y * pi_id;
      std::fprintf(f, "%.4f", s.time_s[i]);
      for (Eigen::Index j = 0; j < 6; ++j)
        std::fprintf(f, ",%.6g,%.6g", s.tau[i](j), tau(j));
      std::fprintf(f, "\n");
    }
    std::fclose(f);
  }
  const sim::TorqueCheck c_nom = sim::predict_torque(
      robot::nominal(), robot::with_payload(robot::arm_parameters(robot::nominal()), told), s,
      JointVec<double>::Zero());

  std::string tracking;
  if (!a.no_tracking) {
    // The tracking measure of docs/identification.md §7: complete with CAD, identified and true
    // parameters.
    sim::ExperimentConfig cfg;
    cfg.plant.seed = useed;
    cfg.plant.payload_kg = payload;
    cfg.controller_payload = told;  // the CAD arm and the gravity run are told it too
    auto run = [&](control::Method m, const robot::StdParams* pi) {
      sim::ExperimentConfig c2 = cfg;
      c2.method = m;
      if (pi != nullptr) {
        c2.use_model_params = true;
        c2.model_params = *pi;
      }
      return sim::compute_metrics(sim::run_experiment(q, c2).log);
    };
    const robot::StdParams pi_true = robot::standard_parameters(plant_truth(useed, payload));
    const sim::MethodMetrics g = run(control::Method::kGravity, nullptr);
    const sim::MethodMetrics cn = run(control::Method::kComplete, nullptr);
    const sim::MethodMetrics ci = run(control::Method::kComplete, &pi_id);
    const sim::MethodMetrics ct = run(control::Method::kComplete, &pi_true);
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "{\"sum_max_error_rad\": {\"gravity\": %.6g, \"complete_nominal\": %.6g, "
                  "\"complete_identified\": %.6g, \"complete_truth\": %.6g}, "
                  "\"improvement_share_identified\": %.4f, \"improvement_share_nominal\": %.4f}",
                  sim::sum_max_error_rad(g), sim::sum_max_error_rad(cn), sim::sum_max_error_rad(ci),
                  sim::sum_max_error_rad(ct),
                  sim::improvement_share(sim::sum_max_error_rad(g), sim::sum_max_error_rad(ci),
                                         sim::sum_max_error_rad(ct)),
                  sim::improvement_share(sim::sum_max_error_rad(g), sim::sum_max_error_rad(cn),
                                         sim::sum_max_error_rad(ct)));
    tracking = buf;
    const std::string md = sim::model_comparison_markdown(
        g, {{"nominal (CAD)", cn}, {"identified", ci}, {"plant truth", ct}});
    if (!sim::write_text(dir + "/tracking.md", md, &err))
      return fail(err);
    std::printf(
        "  tracking: share of the true-parameter improvement over gravity: identified "
        "%.1f %%, nominal %.1f %%\n",
        100 * sim::improvement_share(sim::sum_max_error_rad(g), sim::sum_max_error_rad(ci),
                                     sim::sum_max_error_rad(ct)),
        100 * sim::improvement_share(sim::sum_max_error_rad(g), sim::sum_max_error_rad(cn),
                                     sim::sum_max_error_rad(ct)));
  }
  if (!sim::write_text(dir + "/validation.json", sim::validation_json(c, "p3,p7,p8,p5", tracking),
                       &err))
    return fail(err);
  const JointVec<double> lim = sim::rel_rms_limits();
  bool pass = true;
  std::printf("ffdrive-ident validate: gate path, rel RMS torque error (of peak):\n");
  for (Eigen::Index j = 0; j < 6; ++j) {
    pass = pass && c.rel_rms_error(j) <= lim(j);
    std::printf("  J%ld identified %5.2f %%  (nominal %5.2f %%, limit %.0f %%), peak %.1f N·m\n",
                static_cast<long>(j + 1), 100 * c.rel_rms_error(j), 100 * c_nom.rel_rms_error(j),
                100 * lim(j), c.peak_measured_Nm(j));
  }
  std::printf("  %s -> %s/validation.json\n", pass ? "PASS" : "FAIL", dir.c_str());
  return pass ? 0 : 1;
}

// --- header -----------------------------------------------------------------------------------

int cmd_header(const HeaderArgs& a) {
  std::string err;
  params::ParamSet set;
  if (!sim::load_param_file(a.params, params::identity_of(robot::nominal()), set, &err))
    return fail(err);
  const std::string note = "From " + std::filesystem::path(a.params).filename().string() + ".";
  if (!sim::write_text(a.out, sim::compiled_params_header(set, note), &err))
    return fail(err);
  std::printf("ffdrive-ident header: wrote %s\n", a.out.c_str());
  return 0;
}

// --- all --------------------------------------------------------------------------------------

int cmd_all(const AllArgs& a) {
  std::string err;
  const std::string& dir = a.out;
  if (!make_dir(dir, err))
    return fail(err);
  const auto phase = [&](int k, const char* what) {
    if (!a.quiet)
      std::fprintf(stderr, "ffdrive-ident all: [%d/4] %s\n", k, what);
  };
  ExciteArgs ex;
  ex.out = dir + "/excitation.csv";
  ex.opt.iterations = a.iterations;
  phase(1, "excite");
  if (int rc = cmd_excite(ex); rc != 0)
    return rc;
  RunArgs run;
  run.excitation = dir + "/excitation.csv";
  run.out = dir + "/ident_data.csv";
  run.opt.seed = a.seed;
  run.quiet = a.quiet;
  phase(2, "run");
  if (int rc = cmd_run(run); rc != 0)
    return rc;
  IdentifyArgs id;
  id.data = dir + "/ident_data.csv";
  id.out = dir;
  id.truth_seed = a.seed;
  id.has_truth_seed = true;
  id.excitation = dir + "/excitation.csv";
  phase(3, "identify");
  if (int rc = cmd_identify(id); rc != 0)
    return rc;
  ValidateArgs va;
  va.params = dir + "/params.ffp";
  va.out = dir;
  va.seed = a.seed;
  va.no_tracking = a.no_tracking;
  phase(4, "validate");
  return cmd_validate(va);
}

constexpr const char* kSeedHelp =
    "the plant's seed: its perturbed 'true' parameters and its noise, as in ffdrive-sim";

CLI::App* add_excite(CLI::App& app, ExciteArgs& a) {
  CLI::App* c = app.add_subcommand(
      "excite",
      "Optimise a Fourier excitation (lowest condition number of the column-scaled base "
      "regressor) and write its coefficients.");
  c->add_option("--out", a.out, "the excitation CSV to write")->type_name("FILE")->required();
  cli::add_whole(*c, "--harmonics", a.opt.harmonics, 1, 20, "harmonics per joint");
  cli::add_real(*c, "--base-hz", a.opt.base_frequency_Hz, 0.02, 2.0,
                "base frequency (the period holds every harmonic exactly), Hz", "HZ");
  cli::add_whole(*c, "--periods", a.opt.periods, 1, 20, "periods the run repeats");
  cli::add_whole(*c, "--iterations", a.opt.iterations, 0, 100000,
                 "steps of the (1+1)-evolution strategy");
  cli::add_whole(*c, "--seed", a.opt.seed, 0, 1'000'000'000'000'000ull,
                 "the optimiser's random start");
  return c;
}

CLI::App* add_run(CLI::App& app, RunArgs& a) {
  CLI::App* c = app.add_subcommand(
      "run",
      "Run the excitation on the plant with the firmware's controller (nominal model) and log "
      "encoders and torque at 1 kHz. With --can IF over SocketCAN (lockstep) against "
      "`ffdrive-plant --can IF --torque-actual --excitation FILE [--seed N]`, the torque from "
      "its TPDO2 0x281.");
  c->add_option("--excitation", a.excitation, "the excitation CSV (ffdrive-ident excite)")
      ->type_name("FILE")
      ->required();
  c->add_option("--out", a.out, "the data CSV to write")->type_name("FILE")->required();
  cli::add_whole(*c, "--seed", a.opt.seed, 0, 1'000'000'000'000'000ull,
                 std::string(kSeedHelp) + " (with --can: the noise only, the drive has the plant)");
  cli::add_real(*c, "--payload-kg", a.opt.payload_kg, 0.0, 10.0, "true payload at the tool, kg",
                "KG");
  cli::add_choice(*c, "--method", a.method, {"gravity", "complete"},
                  "the controller's feedforward during the run", "M");
  cli::add_real(*c, "--torque-noise", a.opt.torque_noise_fraction, 0.0, 0.5,
                "white noise on the measured torque, fraction of each motor's rated torque", "F");
  c->add_option("--can", a.can, "run over this SocketCAN interface, ffdrive-plant as the drive")
      ->type_name("IF")
      ->default_str("in-process");
  c->add_flag("--quiet", a.quiet, "no progress lines");
  return c;
}

CLI::App* add_identify(CLI::App& app, IdentifyArgs& a) {
  CLI::App* c = app.add_subcommand(
      "identify",
      "Weighted least squares of the base parameters, friction and offsets, then the "
      "physically consistent fit; writes DIR/params.ffp, DIR/identification.json and "
      "DIR/identification.md.");
  c->add_option("--data", a.data, "the data CSV (ffdrive-ident run)")
      ->type_name("FILE")
      ->required();
  c->add_option("--out", a.out, "output folder")->type_name("DIR")->required();
  cli::add_real(*c, "--cutoff-hz", a.popt.cutoff_Hz, 0.5, 200.0,
                "zero-phase low-pass of the data, Hz", "HZ");
  cli::add_whole(*c, "--decimation", a.popt.decimation, 1, 100, "keep every N-th sample");
  CLI::Option* truth =
      cli::add_whole(*c, "--truth-seed", a.truth_seed, 0, 1'000'000'000'000'000ull,
                     "simulation only: print the plant's true base parameters for this seed "
                     "beside the identified ones");
  truth->default_str("none");
  truth->each([&a](const std::string&) { a.has_truth_seed = true; });
  cli::add_real(*c, "--payload-kg", a.payload_kg, 0.0, 10.0,
                "the payload of the truth (with --truth-seed), kg", "KG");
  c->add_option("--excitation", a.excitation,
                "the excitation CSV, for its condition number in the reports")
      ->type_name("FILE")
      ->default_str("none");
  return c;
}

CLI::App* add_validate(CLI::App& app, ValidateArgs& a) {
  CLI::App* c = app.add_subcommand(
      "validate",
      "On the held-out gate path: the torque prediction error per joint and (unless "
      "--no-tracking) the tracking with the nominal, identified and true models; writes "
      "DIR/validation.json, DIR/validation_torque.csv and DIR/tracking.md.");
  c->add_option("--params", a.params, "the parameter file (ffdrive-ident identify)")
      ->type_name("FILE")
      ->required();
  c->add_option("--out", a.out, "output folder")->type_name("DIR")->required();
  cli::add_whole(*c, "--seed", a.seed, 0, 1'000'000'000'000'000ull, kSeedHelp);
  cli::add_real(*c, "--payload-kg", a.payload_kg, 0.0, 10.0, "true payload at the tool, kg", "KG");
  cli::add_real(*c, "--cutoff-hz", a.popt.cutoff_Hz, 0.5, 200.0,
                "zero-phase low-pass of the held-out data, Hz", "HZ");
  c->add_flag("--no-tracking", a.no_tracking, "skip the four tracking runs");
  return c;
}

CLI::App* add_header(CLI::App& app, HeaderArgs& a) {
  CLI::App* c = app.add_subcommand(
      "header", "Write the generated header the target build compiles in (compiled_params.hpp).");
  c->add_option("--params", a.params, "the parameter file")->type_name("FILE")->required();
  c->add_option("--out", a.out, "the header to write")->type_name("FILE.hpp")->required();
  return c;
}

CLI::App* add_all(CLI::App& app, AllArgs& a) {
  CLI::App* c =
      app.add_subcommand("all",
                         "Excite, run, identify and validate into one folder (DIR/excitation.csv, "
                         "ident_data.csv, params.ffp, identification.*, validation.*).");
  c->add_option("--out", a.out, "output folder")->type_name("DIR")->required();
  cli::add_whole(*c, "--seed", a.seed, 0, 1'000'000'000'000'000ull, kSeedHelp);
  cli::add_whole(*c, "--iterations", a.iterations, 0, 100000,
                 "steps of the excitation's optimiser");
  c->add_flag("--quiet", a.quiet, "no progress lines");
  c->add_flag("--no-tracking", a.no_tracking, "validate without the tracking runs");
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Dynamic parameter identification of the simulated arm, from the excitation to the "
      "parameter file the firmware loads (docs/identification.md). Each command has its own "
      "--help.",
      kProgram};
  const std::string codes =
      "1 validate (and all): a joint's torque error on the gate path misses its limit";
  cli::configure(app, codes);
  app.require_subcommand(1);
  ExciteArgs excite;
  RunArgs run;
  IdentifyArgs identify;
  ValidateArgs validate;
  HeaderArgs header;
  AllArgs all;
  for (CLI::App* c : {add_excite(app, excite), add_run(app, run), add_identify(app, identify),
                      add_validate(app, validate), add_header(app, header), add_all(app, all)})
    cli::configure(*c, codes);
  // `ffdrive-ident help [COMMAND]` as before: the help of the program or of the command.
  std::vector<char*> args(argv, argv + argc);
  static char help_flag[] = "--help";
  if (args.size() >= 2 && std::string(args[1]) == "help") {
    args.erase(args.begin() + 1);
    args.push_back(help_flag);
  }
  if (const int rc = cli::parse(app, static_cast<int>(args.size()), args.data()); rc >= 0)
    return rc;
  if (app.got_subcommand("excite"))
    return cmd_excite(excite);
  if (app.got_subcommand("run"))
    return cmd_run(run);
  if (app.got_subcommand("identify"))
    return cmd_identify(identify);
  if (app.got_subcommand("validate"))
    return cmd_validate(validate);
  if (app.got_subcommand("header"))
    return cmd_header(header);
  return cmd_all(all);
}
