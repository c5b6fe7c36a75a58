// ffdrive-sim: the paper's experiment (§4) on the simulated arm. Plans the gate path, runs the
// firmware's controller against the Simbody plant in lockstep with each method, and writes the
// per-tick CSVs, metrics.json, report.md and manifest.json into --out.
//
// Order: every option and input file is checked and the plan made before anything is written;
// then --out is created and an earlier run's outputs that this run does not write are removed;
// then the runs, their files, the report (with the command that reproduces it) and the manifest.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "ffdrive/params/param_file.hpp"
#include "ffdrive/sim/cli.hpp"
#include "ffdrive/sim/experiment.hpp"
#include "ffdrive/sim/ident.hpp"
#include "ffdrive/sim/ident_io.hpp"
#include "ffdrive/sim/metrics.hpp"
#include "ffdrive/sim/planner.hpp"
#include "ffdrive/sim/report.hpp"
#include "ffdrive/sim/run_record.hpp"
#include "ffdrive/sim/teach_points.hpp"

using namespace ffdrive;
namespace cli = ffdrive::sim::cli;

namespace {

const char* const kProgram = "ffdrive-sim";

// The run-length bound: --speed-scale K stretches the motion by 1/K, and every run keeps each
// tick's row in memory and writes it to its CSV (about 1 kB a row). At K = 0.05 the gate path
// moves for 15.9 s; with --params its five runs are 94 s of plant time, about 80 s of wall time
// and 100 MB of CSV on the 2-core reference machine (docs/programs.md).
constexpr double kMinSpeedScale = 0.05;
// Any path (--points, --path): one run's motion may last this long at most (five runs: about
// 165 s of plant time, 200 MB).
constexpr double kMaxMotionS = 30.0;

struct Options {
  std::string method = "all";
  std::string points_file;  // "" = the built-in Table 2
  std::string path = "p3,p7,p8,p5";
  double payload_kg = 3.0;              // the plant's, and the controller's unless the next is set
  double controller_payload_kg = -1.0;  // < 0: not given (the controller is told payload_kg)
  bool payload_given = false;           // --payload-kg on the command line
  double speed_scale = 1.0;
  std::uint64_t seed = 1;
  std::string scalar = "float";
  std::string out = "build/sim-run";
  std::string params_file;
  bool quiet = false;
};

// Everything read and planned before the first output is written.
struct Inputs {
  std::vector<std::string> methods;
  std::vector<std::string> path;
  sim::PlanOptions plan_opt;
  sim::PlanResult plan;
  std::vector<JointVec<double>> q_points;
  params::ParamSet model_set;
  sim::RunRecord record;
};

void add_options(CLI::App& app, Options& o) {
  cli::add_choice(app, "--method", o.method, {"pd", "gravity", "complete", "all"},
                  "the controller's feedforward, or all three", "M");
  app.add_option("--points", o.points_file, "teach points CSV")
      ->type_name("FILE")
      ->default_str("the paper's Table 2, host_sim/data/gate_points.csv");
  app.add_option("--path", o.path, "comma-separated point names")
      ->type_name("LIST")
      ->default_str(o.path);
  cli::add_real(app, "--payload-kg", o.payload_kg, 0.0, 10.0,
                "the payload at the tool: the plant carries it and the controller is told it "
                "(the nominal payload's shape at this mass)",
                "KG")
      ->each([&o](const std::string&) { o.payload_given = true; });
  cli::add_real(app, "--controller-payload-kg", o.controller_payload_kg, 0.0, 10.0,
                "tell the controller another payload than the plant carries (a mismatch study; "
                "the report says so first)",
                "KG")
      ->default_str("--payload-kg");
  cli::add_whole(app, "--seed", o.seed, 0, UINT64_MAX,
                 "plant parameter perturbation and sensor noise");
  cli::add_choice(app, "--scalar", o.scalar, {"float", "double"},
                  "the controller's scalar (float: the M4F firmware variant)", "S");
  cli::add_real(app, "--speed-scale", o.speed_scale, kMinSpeedScale, 1.0,
                "scales v_max by K, a_max by K² and jerk by K³: the motion lasts 1/K as long "
                "(the lower bound keeps a run to a few minutes and a few hundred MB)",
                "K");
  app.add_option("--out", o.out,
                 "output folder; an earlier run's outputs there that this run does not write "
                 "are removed")
      ->type_name("DIR")
      ->default_str(o.out);
  app.add_option("--params", o.params_file,
                 "the controller's dynamics model from a parameter file (ffdrive-ident); "
                 "complete then also runs with the nominal (CAD) and the plant's true parameters "
                 "and the report compares the three models")
      ->type_name("FILE")
      ->default_str("none: the nominal model");
  app.add_flag("--quiet", o.quiet, "no progress lines");
}

std::string join_path(const std::vector<std::string>& path) {
  std::string joined;
  for (const auto& p : path)
    joined += (joined.empty() ? "" : " → ") + p;
  return joined;
}

// The command as run and a command that reruns it from any directory.
void record_command(sim::RunRecord& r, int argc, char** argv) {
  r.program = kProgram;
  r.version = cli::version_line(kProgram);
  r.commit = cli::commit();
  std::vector<std::string> words = cli::arguments(argc, argv);
  r.command = cli::shell_command(words);
  std::error_code ec;
  r.cwd = std::filesystem::current_path(ec).string();
  words[0] = cli::executable_path(argv[0]);
  r.reproduce = "cd " + cli::shell_quote(r.cwd) + " && " + cli::shell_command(words);
}

// Options, files and the plan; nothing is written. Exit code or -1 to go on.
int load_inputs(const Options& o, int argc, char** argv, Inputs& in) {
  in.methods = o.method == "all" ? std::vector<std::string>{"pd", "gravity", "complete"}
                                 : std::vector<std::string>{o.method};
  in.path = sim::split_path(o.path);
  record_command(in.record, argc, argv);

  const std::string points_file =
      o.points_file.empty() ? sim::default_gate_points_file() : o.points_file;
  sim::TeachPoints points;
  if (const sim::TeachError e = sim::load_teach_points(points_file, points); !e.ok())
    return cli::fail(kProgram, e.what());
  if (const sim::TeachError e = sim::check_path_names(points, in.path); !e.ok())
    return cli::fail(kProgram, e.what());
  sim::InputFile pin;
  pin.role = "teach points";
  if (!sim::identify_file(points_file, pin.file))
    return cli::fail(kProgram, points_file + ": cannot read");
  if (o.points_file.empty()) {
    pin.file.path = "host_sim/data/gate_points.csv";
    pin.note = "built in (the paper's Table 2)";
  }
  in.record.inputs.push_back(pin);

  // The controller's model: a parameter file refused for any reason stops the run (the CAD
  // parameters would silently stand in for the identified ones otherwise).
  if (!o.params_file.empty()) {
    std::string err;
    if (!sim::load_param_file(o.params_file, params::identity_of(robot::nominal()), in.model_set,
                              &err))
      return cli::fail(kProgram, "--params: " + err);
    sim::InputFile f;
    f.role = "parameter file";
    if (!sim::identify_file(o.params_file, f.file))
      return cli::fail(kProgram, o.params_file + ": cannot read");
    // The format's own CRC-32 field (the file's last four bytes, in either format) names the
    // parameter set itself; the loader above has checked the size and the CRC.
    std::FILE* pf = std::fopen(o.params_file.c_str(), "rb");
    std::uint8_t buf[params::kFileSize] = {};
    const std::size_t n = pf != nullptr ? std::fread(buf, 1, sizeof buf, pf) : 0u;
    if (pf != nullptr)
      std::fclose(pf);
    if (n != params::kFileSize && n != params::kFileSizeV1)
      return cli::fail(kProgram, o.params_file + ": cannot read");
    char note[128];
    std::snprintf(note, sizeof note, "%s, format %d%s; its CRC-32 field 0x%08x",
                  (in.model_set.flags & params::kFlagIdentified) != 0u ? "identified" : "nominal",
                  n == params::kFileSizeV1 ? 1 : 2,
                  in.model_set.payload_lumped ? " (payload lumped in)" : "",
                  static_cast<unsigned>(params::detail::get_u32(buf + n - 4)));
    f.note = note;
    in.record.inputs.push_back(f);
    if (in.model_set.payload_lumped && o.controller_payload_kg >= 0.0)
      return cli::fail(kProgram,
                       "--controller-payload-kg: " + o.params_file +
                           " has its payload lumped into link 6 (a format-1 file, no load "
                           "data): the controller's payload cannot be set apart from it");
  }

  in.plan_opt.v_max_m_s *= o.speed_scale;
  in.plan_opt.a_max_m_s2 *= o.speed_scale * o.speed_scale;
  // jerk = ratio·a_max: scaling the ratio by K keeps the whole profile a time-scaled copy.
  in.plan_opt.jerk_ratio_per_s *= o.speed_scale;
  in.plan = sim::plan_path(points, in.path, in.plan_opt, in.q_points);
  if (!in.plan.ok())
    return cli::fail(kProgram, "plan refused: " + in.plan.message);
  if (in.plan.stats.duration_s > kMaxMotionS) {
    char msg[200];
    std::snprintf(msg, sizeof msg,
                  "the planned motion lasts %.1f s, more than the %.0f s one run may take "
                  "(a larger --speed-scale or a shorter --path)",
                  in.plan.stats.duration_s, kMaxMotionS);
    return cli::fail(kProgram, msg);
  }
  return -1;
}

// The CSV names of the runs, in order: each method, then with --params complete's two extra.
std::vector<std::string> run_names(const Options& o, const Inputs& in) {
  std::vector<std::string> names = in.methods;
  if (!o.params_file.empty() && std::find(names.begin(), names.end(), "complete") != names.end()) {
    names.push_back("complete_nominal");
    names.push_back("complete_truth");
  }
  return names;
}

// Creates --out and removes what an earlier run left there that this one will not rewrite (its
// CSVs would otherwise pass for this run's, and the plots made from them).
int prepare_out(const std::string& dir, const std::vector<std::string>& runs) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec)
    return cli::fail(kProgram, "cannot create " + dir + ": " + ec.message());
  std::vector<std::string> will_write = {"metrics.json", "report.md", "manifest.json"};
  for (const std::string& r : runs)
    will_write.push_back(r + ".csv");
  const std::vector<std::string> known = {"pd.csv",
                                          "gravity.csv",
                                          "complete.csv",
                                          "complete_nominal.csv",
                                          "complete_truth.csv",
                                          "metrics.json",
                                          "report.md",
                                          "manifest.json",
                                          "encoders_start.png",
                                          "tracking_error.png",
                                          "tool_accel.png",
                                          "tool_accel_after_stop.png",
                                          "base_accel.png"};
  const std::vector<std::string> stale = sim::stale_outputs(dir, will_write, known);
  std::string removed;
  for (const std::string& n : stale) {
    std::filesystem::remove(dir + "/" + n, ec);
    if (ec)
      return cli::fail(kProgram, "cannot remove the stale " + dir + "/" + n + ": " + ec.message());
    removed += (removed.empty() ? "" : ", ") + n;
  }
  if (!removed.empty())
    std::printf("ffdrive-sim: removed an earlier run's outputs from %s: %s\n", dir.c_str(),
                removed.c_str());
  return -1;
}

int run(const Options& o, Inputs& in) {
  const std::vector<std::string> runs = run_names(o, in);
  sim::ExperimentConfig cfg;
  if (!o.params_file.empty()) {
    cfg.use_model_params = true;
    cfg.model_params = in.model_set.std_params();
  }
  cfg.scalar = o.scalar == "float" ? sim::Scalar::kFloat : sim::Scalar::kDouble;
  cfg.plant.seed = o.seed;
  cfg.plant.payload_kg = o.payload_kg;
  cfg.progress = !o.quiet;
  // The controller's payload (load data): --controller-payload-kg, else --payload-kg; a
  // parameter file with load data brings its own payload, which an explicit --payload-kg
  // replaces. A lumped file (format 1) has no load data: its model is used as it is.
  const bool lumped = !o.params_file.empty() && in.model_set.payload_lumped;
  if (!o.params_file.empty() && !lumped) {
    cfg.use_model_params = false;
    cfg.use_arm_params = true;
    cfg.arm_params = in.model_set.arm_params();
  }
  if (o.controller_payload_kg >= 0.0)
    cfg.controller_payload = sim::payload_from_mass(o.controller_payload_kg);
  else if (!o.params_file.empty() && !lumped && !o.payload_given)
    cfg.controller_payload = in.model_set.payload;
  else
    cfg.controller_payload = sim::payload_from_mass(o.payload_kg);

  // The length of the whole job before it starts: per run one row per tick, as
  // run_experiment logs them (boot, rest, the points and two more to reach the hold, the hold).
  const std::size_t run_ticks = 1 + static_cast<std::size_t>(cfg.settle_s / kTick_s + 0.5) +
                                in.q_points.size() + 2 +
                                static_cast<std::size_t>(cfg.after_stop_s / kTick_s + 0.5);
  const double run_s = static_cast<double>(run_ticks) * kTick_s;
  std::printf("ffdrive-sim: path %s, %zu ticks (%.3f s) of motion, seed %llu, payload %.2f kg\n",
              join_path(in.path).c_str(), in.plan.stats.ticks, in.plan.stats.duration_s,
              static_cast<unsigned long long>(o.seed), o.payload_kg);
  if (lumped)
    std::printf("ffdrive-sim: the controller's payload is lumped into its model (format-1 file)\n");
  else if (std::abs(cfg.controller_payload.mass_kg - o.payload_kg) > 1e-12)
    std::printf("ffdrive-sim: the controller is told %.2f kg (the plant carries %.2f kg)\n",
                cfg.controller_payload.mass_kg, o.payload_kg);
  std::printf(
      "ffdrive-sim: planned %zu run%s of %zu ticks (%.3f s of plant time) each: %zu ticks, "
      "%.1f s in all\n",
      runs.size(), runs.size() == 1 ? "" : "s", run_ticks, run_s, runs.size() * run_ticks,
      static_cast<double>(runs.size()) * run_s);
  if (!o.params_file.empty()) {
    std::printf("ffdrive-sim: controller model from %s (%s)\n", o.params_file.c_str(),
                (in.model_set.flags & params::kFlagIdentified) != 0u ? "identified" : "nominal");
  }
  std::fflush(stdout);

  if (const int rc = prepare_out(o.out, runs); rc >= 0)
    return rc;

  std::vector<std::pair<std::string, sim::MethodMetrics>> all;
  sim::MetricsConfig mcfg;
  robot::Description plant_truth = robot::nominal();
  control::Gains<double> gains;
  int incomplete = 0;
  std::size_t phase = 0;
  auto announce = [&](const std::string& name) {
    if (!o.quiet)
      std::fprintf(stderr, "ffdrive-sim: [%zu/%zu] %s\n", ++phase, runs.size(), name.c_str());
  };
  for (const std::string& m : in.methods) {
    cfg.method = m == "pd"        ? control::Method::kPd
                 : m == "gravity" ? control::Method::kGravity
                                  : control::Method::kComplete;
    announce(m);
    const sim::ExperimentResult r = sim::run_experiment(in.q_points, cfg);
    if (r.log.empty())
      return cli::fail(kProgram, m + ": " + r.message);
    if (!r.completed) {
      std::fprintf(stderr, "ffdrive-sim: %s: %s\n", m.c_str(), r.message.c_str());
      ++incomplete;
    }
    gains = r.gains;
    const std::string csv = o.out + "/" + m + ".csv";
    if (!sim::write_csv(csv, r.log))
      return cli::fail(kProgram, "cannot write " + csv);
    const sim::MethodMetrics mm = sim::compute_metrics(r.log, mcfg);
    double max_err = 0.0;
    for (double e : mm.max_abs_error_rad)
      max_err = std::max(max_err, e);
    std::printf("  %-8s max |e| %.5f rad, saturated ticks %zu, faults %zu -> %s\n", m.c_str(),
                max_err, mm.saturated_ticks, mm.faults, csv.c_str());
    std::fflush(stdout);
    all.emplace_back(m, mm);
  }
  {
    sim::Plant probe(cfg.plant);
    plant_truth = probe.true_description();
  }
  // With a parameter file: complete also with the CAD and the true parameters (the model
  // comparison of docs/identification.md §7).
  std::string model_comparison;
  const auto complete_it =
      std::find_if(all.begin(), all.end(), [](const auto& p) { return p.first == "complete"; });
  const auto gravity_it =
      std::find_if(all.begin(), all.end(), [](const auto& p) { return p.first == "gravity"; });
  if (!o.params_file.empty() && complete_it != all.end()) {
    // Copies: all grows below, which invalidates the iterators.
    const sim::MethodMetrics identified = complete_it->second;
    const bool have_gravity = gravity_it != all.end();
    const sim::MethodMetrics gravity = have_gravity ? gravity_it->second : sim::MethodMetrics{};
    std::vector<sim::ModelRun> model_runs;
    const robot::StdParams pi_true = robot::standard_parameters(plant_truth);
    for (const char* which : {"nominal", "truth"}) {
      sim::ExperimentConfig c2 = cfg;
      c2.method = control::Method::kComplete;
      c2.use_model_params = std::string(which) == "truth";
      c2.use_arm_params = false;  // nominal: the CAD arm with the run's controller payload
      c2.model_params = pi_true;
      const std::string name = std::string("complete_") + which;
      announce(name);
      const sim::ExperimentResult r = sim::run_experiment(in.q_points, c2);
      if (r.log.empty())
        return cli::fail(kProgram, name + ": " + r.message);
      const std::string csv = o.out + "/" + name + ".csv";
      if (!sim::write_csv(csv, r.log))
        return cli::fail(kProgram, "cannot write " + csv);
      const sim::MethodMetrics mm = sim::compute_metrics(r.log, mcfg);
      all.emplace_back(name, mm);
      model_runs.push_back({std::string(which) == "truth" ? "plant truth" : "nominal (CAD)", mm});
      std::printf("  %-16s Σ max |e| %.5f rad -> %s\n", name.c_str(), sim::sum_max_error_rad(mm),
                  csv.c_str());
    }
    model_runs.insert(model_runs.begin() + 1, sim::ModelRun{"identified", identified});
    if (have_gravity) {
      model_comparison = sim::model_comparison_markdown(gravity, model_runs);
      const double share = sim::improvement_share(
          sim::sum_max_error_rad(gravity), sim::sum_max_error_rad(identified),
          sim::sum_max_error_rad(model_runs.back().metrics));
      model_comparison +=
          std::string("Identified model: ") + (share >= 0.9 ? "reaches" : "does NOT reach") +
          " 90 % of the improvement that the true parameters give (" +
          [&] {
            char b[32];
            std::snprintf(b, sizeof b, "%.1f", 100.0 * share);
            return std::string(b);
          }() +
          " %). `pd`, `gravity` and `complete` above ran with the identified parameters from `" +
          std::filesystem::path(o.params_file).filename().string() +
          "`; the parameter tables list the CAD description, which the identified file "
          "replaces.\n";
      std::printf("  identified model: %.1f %% of the true-parameter improvement over gravity\n",
                  100.0 * share);
    }
  }
  if (!sim::write_metrics_json(o.out + "/metrics.json", all, mcfg))
    return cli::fail(kProgram, "cannot write " + o.out + "/metrics.json");

  sim::RunRecord& rec = in.record;
  for (const std::string& r : runs) {
    if (!sim::add_output(rec, o.out, r + ".csv", "csv", r))
      return cli::fail(kProgram, "cannot read back " + o.out + "/" + r + ".csv");
  }
  if (!sim::add_output(rec, o.out, "metrics.json", "metrics"))
    return cli::fail(kProgram, "cannot read back " + o.out + "/metrics.json");

  sim::ReportInput rin;
  rin.methods = all;
  rin.plant = &plant_truth;
  rin.controller = &robot::nominal();
  rin.controller_payload = &cfg.controller_payload;
  rin.controller_payload_lumped = lumped;
  rin.plant_config = cfg.plant;
  rin.metrics_config = mcfg;
  const sim::PlanStats& ps = in.plan.stats;
  char notes[2048];
  std::snprintf(
      notes, sizeof notes,
      "- Command: `%s` in `%s`, %s (the last section reproduces it)\n"
      "- Path: %s from `%s`; %zu ticks of 1 ms (%.3f s of motion); S-curve v_max "
      "%.0f mm/s, a_max %.0f mm/s², j_max %.0f mm/s³\n"
      "- Peak joint speeds of the plan (rad/s): %.2f %.2f %.2f %.2f %.2f %.2f\n"
      "- Controller: %s scalar, PD gains Kp (N·m/rad) %.0f %.0f %.0f %.0f %.0f %.0f, "
      "Kd (N·m·s/rad) %.1f %.1f %.1f %.1f %.1f %.1f (placed at 8 Hz, ζ 0.9 on M(q₀))\n",
      rec.command.c_str(), rec.cwd.c_str(), rec.version.c_str(), join_path(in.path).c_str(),
      std::filesystem::path(rec.inputs.front().file.path).filename().c_str(), ps.ticks,
      ps.duration_s, in.plan_opt.v_max_m_s * 1e3, in.plan_opt.a_max_m_s2 * 1e3,
      in.plan_opt.j_max_m_s3() * 1e3, ps.peak_qd_rad_s(0), ps.peak_qd_rad_s(1), ps.peak_qd_rad_s(2),
      ps.peak_qd_rad_s(3), ps.peak_qd_rad_s(4), ps.peak_qd_rad_s(5), o.scalar.c_str(),
      gains.kp_Nm_per_rad(0), gains.kp_Nm_per_rad(1), gains.kp_Nm_per_rad(2),
      gains.kp_Nm_per_rad(3), gains.kp_Nm_per_rad(4), gains.kp_Nm_per_rad(5),
      gains.kd_Nms_per_rad(0), gains.kd_Nms_per_rad(1), gains.kd_Nms_per_rad(2),
      gains.kd_Nms_per_rad(3), gains.kd_Nms_per_rad(4), gains.kd_Nms_per_rad(5));
  rin.run_notes = notes;
  if (!o.params_file.empty()) {
    rin.run_notes +=
        "- Controller model: parameters from `" +
        std::filesystem::path(o.params_file).filename().string() + "` (" +
        ((in.model_set.flags & params::kFlagIdentified) != 0u ? "identified" : "nominal") +
        ", validated: CRC, layout, robot identity)\n";
  }
  rin.model_comparison = model_comparison;
  rin.record = rec;
  if (!sim::write_report(o.out + "/report.md", rin))
    return cli::fail(kProgram, "cannot write " + o.out + "/report.md");
  if (!sim::add_output(rec, o.out, "report.md", "report"))
    return cli::fail(kProgram, "cannot read back " + o.out + "/report.md");
  std::string err;
  if (!sim::write_text(o.out + "/manifest.json", sim::manifest_json(rec), &err))
    return cli::fail(kProgram, err);
  std::string written;
  for (const sim::OutputFile& f : rec.outputs)
    written += (written.empty() ? "" : ", ") + f.name;
  std::printf("ffdrive-sim: wrote into %s: %s, manifest.json\n", o.out.c_str(), written.c_str());
  return incomplete == 0 ? cli::kExitOk : cli::kExitGoalMissed;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "The paper's experiment on the simulated arm: plans the gate path, runs the firmware's "
      "controller against the Simbody plant in lockstep with each method and writes per-tick "
      "CSVs, metrics.json, report.md (with the command that reproduces the run) and "
      "manifest.json into --out.",
      kProgram};
  Options o;
  add_options(app, o);
  cli::configure(app,
                 "1 a method's run did not complete (a fault latched, or it did not end "
                 "holding); its files are written all the same");
  if (const int rc = cli::parse(app, argc, argv); rc >= 0)
    return rc;
  Inputs in;
  if (const int rc = load_inputs(o, argc, argv, in); rc >= 0)
    return rc;
  return run(o, in);
}
