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
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "ffdrive/sim/base_params.hpp"
#include "ffdrive/sim/experiment.hpp"
#include "ffdrive/sim/ident.hpp"
#include "ffdrive/sim/ident_io.hpp"
#include "ffdrive/sim/planner.hpp"
#include "ffdrive/sim/plant.hpp"
#include "ffdrive/sim/teach_points.hpp"

using namespace ffdrive;

namespace {

constexpr double kRadToDeg = 180.0 / 3.14159265358979323846;

void usage(std::FILE* f) {
  std::fprintf(
      f,
      "usage: ffdrive-ident COMMAND [options]\n"
      "commands:\n"
      "  excite   --out FILE [--harmonics H] [--base-hz F] [--periods P] [--iterations N]\n"
      "           [--seed N]          optimise a Fourier excitation (lowest cond of the\n"
      "                               column-scaled base regressor), write its coefficients\n"
      "  run      --excitation FILE --out FILE [--seed N] [--payload-kg KG]\n"
      "           [--method gravity|complete] [--torque-noise F] [--can IF]\n"
      "                               run it on the plant, log encoders and torque at 1 kHz;\n"
      "                               --can IF: over SocketCAN (lockstep) against\n"
      "                               `ffdrive-plant --can IF --torque-actual --excitation\n"
      "                               FILE [--seed N]`, the torque from its TPDO2 0x281\n"
      "  identify --data FILE --out DIR [--cutoff-hz F] [--decimation N] [--truth-seed N]\n"
      "           [--payload-kg KG] [--excitation FILE]\n"
      "                               WLS of the base parameters + friction + offsets;\n"
      "                               writes DIR/params.ffp, identification.{json,md}\n"
      "  validate --params FILE --out DIR [--seed N] [--payload-kg KG] [--cutoff-hz F]\n"
      "           [--no-tracking]\n"
      "                               held-out gate path: torque prediction error per joint\n"
      "                               and tracking with nominal/identified/true models;\n"
      "                               writes DIR/validation.json\n"
      "  header   --params FILE --out FILE.hpp\n"
      "                               the generated header the target build compiles in\n"
      "  all      --out DIR [--seed N] [--iterations N]   excite, run, identify, validate\n"
      "--seed is the plant's (its perturbed 'true' parameters and noise), as in ffdrive-sim.\n");
}

int fail(const std::string& msg) {
  std::fprintf(stderr, "ffdrive-ident: error: %s\n", msg.c_str());
  return 2;
}

// Options as name -> value; flags without value map to "".
struct Args {
  std::map<std::string, std::string> values;
  bool has(const std::string& k) const { return values.count(k) != 0; }
  std::string get(const std::string& k, const std::string& dflt = "") const {
    const auto it = values.find(k);
    return it == values.end() ? dflt : it->second;
  }
};

bool parse_args(int argc, char** argv, const std::vector<std::string>& with_value,
                const std::vector<std::string>& flags, Args& out, std::string& err) {
  for (int i = 2; i < argc; ++i) {
    const std::string a = argv[i];
    bool known = false;
    for (const auto& w : with_value) {
      if (a == w) {
        if (i + 1 >= argc) {
          err = a + " needs a value";
          return false;
        }
        out.values[a] = argv[++i];
        known = true;
      }
    }
    for (const auto& f : flags) {
      if (a == f) {
        out.values[a] = "";
        known = true;
      }
    }
    if (!known) {
      err = "unknown option '" + a + "' for '" + argv[1] + "'";
      return false;
    }
  }
  return true;
}

bool num(const Args& a, const std::string& key, double lo, double hi, double& v, std::string& err) {
  if (!a.has(key))
    return true;
  const std::string s = a.get(key);
  char* end = nullptr;
  errno = 0;
  const double x = std::strtod(s.c_str(), &end);
  if (s.empty() || *end != '\0' || errno != 0 || !std::isfinite(x) || x < lo || x > hi) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s must be a number from %g to %g, not '%s'", key.c_str(), lo,
                  hi, s.c_str());
    err = buf;
    return false;
  }
  v = x;
  return true;
}

bool whole(const Args& a, const std::string& key, double lo, double hi, int& v, std::string& err) {
  double x = v;
  if (!num(a, key, lo, hi, x, err))
    return false;
  if (x != std::floor(x)) {
    err = key + " must be a whole number";
    return false;
  }
  v = static_cast<int>(x);
  return true;
}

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

int cmd_excite(const Args& a, sim::Excitation* result = nullptr) {
  sim::ExcitationOptions opt;
  std::string err;
  double seed = 1;
  if (!whole(a, "--harmonics", 1, 20, opt.harmonics, err) ||
      !num(a, "--base-hz", 0.02, 2.0, opt.base_frequency_Hz, err) ||
      !whole(a, "--periods", 1, 20, opt.periods, err) ||
      !whole(a, "--iterations", 0, 100000, opt.iterations, err) ||
      !num(a, "--seed", 0, 1e15, seed, err))
    return fail(err);
  opt.seed = static_cast<std::uint64_t>(seed);
  if (!a.has("--out"))
    return fail("excite needs --out FILE");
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
  if (!sim::write_excitation(a.get("--out"), e, &err))
    return fail(err);
  std::printf("  wrote %s\n", a.get("--out").c_str());
  if (result != nullptr)
    *result = e;
  return 0;
}

// --- run --------------------------------------------------------------------------------------

int cmd_run(const Args& a) {
  std::string err;
  if (!a.has("--excitation") || !a.has("--out"))
    return fail("run needs --excitation FILE and --out FILE");
  sim::Excitation e;
  if (!sim::read_excitation(a.get("--excitation"), e, &err))
    return fail(err);
  sim::RunOptions opt;
  double seed = 1;
  if (!num(a, "--seed", 0, 1e15, seed, err) ||
      !num(a, "--payload-kg", 0, 10, opt.payload_kg, err) ||
      !num(a, "--torque-noise", 0, 0.5, opt.torque_noise_fraction, err))
    return fail(err);
  opt.seed = static_cast<std::uint64_t>(seed);
  const std::string m = a.get("--method", "complete");
  if (m == "gravity")
    opt.method = control::Method::kGravity;
  else if (m == "complete")
    opt.method = control::Method::kComplete;
  else
    return fail("--method must be gravity or complete, not '" + m + "'");
  opt.progress = !a.has("--quiet");
  sim::IdentData d;
  if (a.has("--can")) {
    const std::string ifname = a.get("--can");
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
  if (!sim::write_ident_data(a.get("--out"), d, &err))
    return fail(err);
  std::printf("  %zu samples at 1 kHz -> %s\n", d.time_s.size(), a.get("--out").c_str());
  return 0;
}

// --- identify ---------------------------------------------------------------------------------

int cmd_identify(const Args& a) {
  std::string err;
  if (!a.has("--data") || !a.has("--out"))
    return fail("identify needs --data FILE and --out DIR");
  sim::ProcessOptions popt;
  double truth_seed = -1, payload = 3.0;
  if (!num(a, "--cutoff-hz", 0.5, 200, popt.cutoff_Hz, err) ||
      !whole(a, "--decimation", 1, 100, popt.decimation, err) ||
      !num(a, "--truth-seed", 0, 1e15, truth_seed, err) ||
      !num(a, "--payload-kg", 0, 10, payload, err))
    return fail(err);
  sim::IdentData d;
  if (!sim::read_ident_data(a.get("--data"), d, &err))
    return fail(err);
  double exc_cond = std::nan("");
  if (a.has("--excitation")) {
    sim::Excitation e;
    if (!sim::read_excitation(a.get("--excitation"), e, &err))
      return fail(err);
    exc_cond = e.condition_number;
  }
  const std::string dir = a.get("--out");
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
  if (truth_seed >= 0) {
    beta_truth = sim::to_base(bp, robot::standard_parameters(plant_truth(
                                      static_cast<std::uint64_t>(truth_seed), payload)));
  }
  const Eigen::VectorXd beta_nominal =
      sim::to_base(bp, robot::standard_parameters(robot::nominal()));

  const params::ParamSet set =
      params::ParamSet::from(params::identity_of(robot::nominal()), id.pi, params::kFlagIdentified);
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
                std::filesystem::path(a.get("--data")).filename().c_str(), d.time_s.size(),
                popt.cutoff_Hz, popt.decimation, id.rows, bp.num_base, exc_cond,
                id.condition_number, id.residual_rms_Nm(0), id.residual_rms_Nm(1),
                id.residual_rms_Nm(2), id.residual_rms_Nm(3), id.residual_rms_Nm(4),
                id.residual_rms_Nm(5), 100 * fit.rel_rms_error(0), 100 * fit.rel_rms_error(1),
                100 * fit.rel_rms_error(2), 100 * fit.rel_rms_error(3), 100 * fit.rel_rms_error(4),
                100 * fit.rel_rms_error(5), id.offset_Nm(0), id.offset_Nm(1), id.offset_Nm(2),
                id.offset_Nm(3), id.offset_Nm(4), id.offset_Nm(5), id.unconstrained.summary.c_str(),
                100 * fit_free.rel_rms_error(0), 100 * fit_free.rel_rms_error(1),
                100 * fit_free.rel_rms_error(2), 100 * fit_free.rel_rms_error(3),
                100 * fit_free.rel_rms_error(4), 100 * fit_free.rel_rms_error(5),
                id.consistent.chi2_increase, bp.num_base, id.consistent.iterations,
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

int cmd_validate(const Args& a) {
  std::string err;
  if (!a.has("--params") || !a.has("--out"))
    return fail("validate needs --params FILE and --out DIR");
  double seed = 1, payload = 3.0;
  sim::ProcessOptions popt;
  // The gate path's jerk phases last ~20 ms: its torque has content to ~25 Hz, so the held-out
  // comparison filters at 20 Hz (the excitation, <= 1 Hz, is identified at 10 Hz).
  popt.cutoff_Hz = 20.0;
  if (!num(a, "--seed", 0, 1e15, seed, err) || !num(a, "--payload-kg", 0, 10, payload, err) ||
      !num(a, "--cutoff-hz", 0.5, 200, popt.cutoff_Hz, err))
    return fail(err);
  params::ParamSet set;
  if (!sim::load_param_file(a.get("--params"), params::identity_of(robot::nominal()), set, &err))
    return fail(err);
  const std::string dir = a.get("--out");
  if (!make_dir(dir, err))
    return fail(err);
  std::vector<JointVec<double>> q;
  if (!gate_points(q, err))
    return fail(err);
  const auto useed = static_cast<std::uint64_t>(seed);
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
  const sim::TorqueCheck c =
      sim::predict_torque(robot::nominal(), set.std_params(), s, JointVec<double>::Zero());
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
    const robot::StdParams pi = set.std_params();
    for (std::size_t i = 0; i < s.q.size(); ++i) {
      sim::sample_regressor(model, data, s, i, y);
      const JointVec<double> tau = y * pi;
      std::fprintf(f, "%.4f", s.time_s[i]);
      for (Eigen::Index j = 0; j < 6; ++j)
        std::fprintf(f, ",%.6g,%.6g", s.tau[i](j), tau(j));
      std::fprintf(f, "\n");
    }
    std::fclose(f);
  }
  const sim::TorqueCheck c_nom = sim::predict_torque(
      robot::nominal(), robot::standard_parameters(robot::nominal()), s, JointVec<double>::Zero());

  std::string tracking;
  if (!a.has("--no-tracking")) {
    // The tracking measure of docs/identification.md §7: complete with CAD, identified and true
    // parameters.
    sim::ExperimentConfig cfg;
    cfg.plant.seed = useed;
    cfg.plant.payload_kg = payload;
    auto run = [&](control::Method m, const robot::StdParams* pi) {
      sim::ExperimentConfig c2 = cfg;
      c2.method = m;
      if (pi != nullptr) {
        c2.use_model_params = true;
        c2.model_params = *pi;
      }
      return sim::compute_metrics(sim::run_experiment(q, c2).log);
    };
    const robot::StdParams pi_id = set.std_params();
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

int cmd_header(const Args& a) {
  std::string err;
  if (!a.has("--params") || !a.has("--out"))
    return fail("header needs --params FILE and --out FILE.hpp");
  params::ParamSet set;
  if (!sim::load_param_file(a.get("--params"), params::identity_of(robot::nominal()), set, &err))
    return fail(err);
  const std::string note =
      "From " + std::filesystem::path(a.get("--params")).filename().string() + ".";
  if (!sim::write_text(a.get("--out"), sim::compiled_params_header(set, note), &err))
    return fail(err);
  std::printf("ffdrive-ident header: wrote %s\n", a.get("--out").c_str());
  return 0;
}

// --- all --------------------------------------------------------------------------------------

int cmd_all(const Args& a) {
  std::string err;
  if (!a.has("--out"))
    return fail("all needs --out DIR");
  const std::string dir = a.get("--out");
  if (!make_dir(dir, err))
    return fail(err);
  const std::string seed = a.get("--seed", "1");
  Args ex;
  ex.values["--out"] = dir + "/excitation.csv";
  if (a.has("--iterations"))
    ex.values["--iterations"] = a.get("--iterations");
  if (int rc = cmd_excite(ex); rc != 0)
    return rc;
  Args run;
  run.values = {{"--excitation", dir + "/excitation.csv"},
                {"--out", dir + "/ident_data.csv"},
                {"--seed", seed}};
  if (a.has("--quiet"))
    run.values["--quiet"] = "";
  if (int rc = cmd_run(run); rc != 0)
    return rc;
  Args id;
  id.values = {{"--data", dir + "/ident_data.csv"},
               {"--out", dir},
               {"--truth-seed", seed},
               {"--excitation", dir + "/excitation.csv"}};
  if (int rc = cmd_identify(id); rc != 0)
    return rc;
  Args va;
  va.values = {{"--params", dir + "/params.ffp"}, {"--out", dir}, {"--seed", seed}};
  if (a.has("--no-tracking"))
    va.values["--no-tracking"] = "";
  return cmd_validate(va);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    usage(stderr);
    return 2;
  }
  const std::string cmd = argv[1];
  if (cmd == "--help" || cmd == "-h" || cmd == "help") {
    usage(stdout);
    return 0;
  }
  Args a;
  std::string err;
  if (cmd == "excite") {
    if (!parse_args(argc, argv,
                    {"--out", "--harmonics", "--base-hz", "--periods", "--iterations", "--seed"},
                    {}, a, err))
      return fail(err);
    return cmd_excite(a);
  }
  if (cmd == "run") {
    if (!parse_args(argc, argv,
                    {"--excitation", "--out", "--seed", "--payload-kg", "--method",
                     "--torque-noise", "--can"},
                    {"--quiet"}, a, err))
      return fail(err);
    return cmd_run(a);
  }
  if (cmd == "identify") {
    if (!parse_args(argc, argv,
                    {"--data", "--out", "--cutoff-hz", "--decimation", "--truth-seed",
                     "--payload-kg", "--excitation"},
                    {}, a, err))
      return fail(err);
    return cmd_identify(a);
  }
  if (cmd == "validate") {
    if (!parse_args(argc, argv, {"--params", "--out", "--seed", "--payload-kg", "--cutoff-hz"},
                    {"--no-tracking"}, a, err))
      return fail(err);
    return cmd_validate(a);
  }
  if (cmd == "header") {
    if (!parse_args(argc, argv, {"--params", "--out"}, {}, a, err))
      return fail(err);
    return cmd_header(a);
  }
  if (cmd == "all") {
    if (!parse_args(argc, argv, {"--out", "--seed", "--iterations"}, {"--quiet", "--no-tracking"},
                    a, err))
      return fail(err);
    return cmd_all(a);
  }
  usage(stderr);
  return fail("unknown command '" + cmd + "' (excite, run, identify, validate, header, all)");
}
