// ffdrive-sim: the paper's experiment (§4) on the simulated arm. Plans the gate path, runs the
// firmware's controller against the Simbody plant in lockstep with each method, and writes the
// per-tick CSVs, metrics.json and report.md into --out.
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

#include "ffdrive/params/param_file.hpp"
#include "ffdrive/sim/experiment.hpp"
#include "ffdrive/sim/ident.hpp"
#include "ffdrive/sim/ident_io.hpp"
#include "ffdrive/sim/metrics.hpp"
#include "ffdrive/sim/planner.hpp"
#include "ffdrive/sim/report.hpp"
#include "ffdrive/sim/teach_points.hpp"

using namespace ffdrive;

namespace {

void usage(std::FILE* f) {
  std::fprintf(
      f,
      "usage: ffdrive-sim [options]\n"
      "  --method M        pd | gravity | complete | all   (default all)\n"
      "  --points FILE     teach points CSV (default: the paper's Table 2)\n"
      "  --path LIST       comma-separated point names (default p3,p7,p8,p5)\n"
      "  --payload-kg KG   true payload at the tool (default 3)\n"
      "  --seed N          plant parameter perturbation and sensor noise (default 1)\n"
      "  --scalar S        float | double: the controller's scalar (default float,\n"
      "                    the M4F firmware variant)\n"
      "  --speed-scale K   scale v_max, a_max (K^2) and jerk (K^3) of the plan (default 1)\n"
      "  --out DIR         output folder (default build/report)\n"
      "  --params FILE     the controller's dynamics model from a parameter file (ffdrive-ident);\n"
      "                    complete then also runs with the nominal (CAD) and the plant's true\n"
      "                    parameters and the report compares the three models\n"
      "  --quiet           no progress line\n");
}

bool parse_double(const char* s, double& out) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s, &end);
  if (end == s || *end != '\0' || errno != 0 || !std::isfinite(v))
    return false;
  out = v;
  return true;
}

bool parse_u64(const char* s, std::uint64_t& out) {
  char* end = nullptr;
  errno = 0;
  if (*s == '-')
    return false;
  const unsigned long long v = std::strtoull(s, &end, 10);
  if (end == s || *end != '\0' || errno != 0)
    return false;
  out = v;
  return true;
}

int fail(const std::string& msg) {
  std::fprintf(stderr, "ffdrive-sim: error: %s\n", msg.c_str());
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> methods = {"pd", "gravity", "complete"};
  std::string points_file = sim::default_gate_points_file();
  std::vector<std::string> path = sim::default_gate_path();
  std::string out_dir = "build/report";
  double payload_kg = 3.0;
  double speed_scale = 1.0;
  std::uint64_t seed = 1;
  sim::Scalar scalar = sim::Scalar::kFloat;
  bool progress = true;
  std::string params_file;

  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* name) -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "ffdrive-sim: error: %s needs a value\n", name);
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      usage(stdout);
      return 0;
    } else if (a == "--method") {
      const std::string m = value("--method");
      if (m == "all") {
        methods = {"pd", "gravity", "complete"};
      } else if (m == "pd" || m == "gravity" || m == "complete") {
        methods = {m};
      } else {
        return fail("--method must be pd, gravity, complete or all, not '" + m + "'");
      }
    } else if (a == "--points") {
      points_file = value("--points");
    } else if (a == "--path") {
      path = sim::split_path(value("--path"));
    } else if (a == "--payload-kg") {
      if (!parse_double(value("--payload-kg"), payload_kg) || payload_kg < 0.0 ||
          payload_kg > 10.0) {
        return fail("--payload-kg must be a number from 0 to 10");
      }
    } else if (a == "--seed") {
      if (!parse_u64(value("--seed"), seed))
        return fail("--seed must be a whole number >= 0");
    } else if (a == "--scalar") {
      const std::string s = value("--scalar");
      if (s == "float") {
        scalar = sim::Scalar::kFloat;
      } else if (s == "double") {
        scalar = sim::Scalar::kDouble;
      } else {
        return fail("--scalar must be float or double, not '" + s + "'");
      }
    } else if (a == "--speed-scale") {
      if (!parse_double(value("--speed-scale"), speed_scale) || speed_scale <= 0.0 ||
          speed_scale > 1.0) {
        return fail("--speed-scale must be in (0, 1]");
      }
    } else if (a == "--out") {
      out_dir = value("--out");
    } else if (a == "--params") {
      params_file = value("--params");
    } else if (a == "--quiet") {
      progress = false;
    } else {
      usage(stderr);
      return fail("unknown option '" + a + "'");
    }
  }

  sim::TeachPoints points;
  if (const sim::TeachError e = sim::load_teach_points(points_file, points); !e.ok()) {
    return fail(e.what());
  }
  if (const sim::TeachError e = sim::check_path_names(points, path); !e.ok()) {
    return fail(e.what());
  }
  sim::PlanOptions plan_opt;
  plan_opt.v_max_m_s *= speed_scale;
  plan_opt.a_max_m_s2 *= speed_scale * speed_scale;
  // jerk = ratio·a_max: scaling the ratio by K keeps the whole profile a time-scaled copy.
  plan_opt.jerk_ratio_per_s *= speed_scale;
  std::vector<JointVec<double>> q_points;
  const sim::PlanResult plan = sim::plan_path(points, path, plan_opt, q_points);
  if (!plan.ok())
    return fail("plan refused: " + plan.message);

  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec)
    return fail("cannot create " + out_dir + ": " + ec.message());

  std::string joined;
  for (const auto& p : path)
    joined += (joined.empty() ? "" : " → ") + p;
  std::printf("ffdrive-sim: path %s, %zu ticks (%.3f s), seed %llu, payload %.2f kg\n",
              joined.c_str(), plan.stats.ticks, plan.stats.duration_s,
              static_cast<unsigned long long>(seed), payload_kg);

  // The controller's model: a parameter file refused for any reason stops the run (the CAD
  // parameters would silently stand in for the identified ones otherwise).
  params::ParamSet model_set;
  if (!params_file.empty()) {
    std::string err;
    if (!sim::load_param_file(params_file, params::identity_of(robot::nominal()), model_set,
                              &err)) {
      return fail("--params: " + err);
    }
    std::printf("ffdrive-sim: controller model from %s (%s)\n", params_file.c_str(),
                (model_set.flags & params::kFlagIdentified) != 0u ? "identified" : "nominal");
  }

  std::vector<std::pair<std::string, sim::MethodMetrics>> all;
  sim::ExperimentConfig cfg;
  if (!params_file.empty()) {
    cfg.use_model_params = true;
    cfg.model_params = model_set.std_params();
  }
  cfg.scalar = scalar;
  cfg.plant.seed = seed;
  cfg.plant.payload_kg = payload_kg;
  cfg.progress = progress;
  sim::MetricsConfig mcfg;
  robot::Description plant_truth = robot::nominal();
  control::Gains<double> gains;
  int incomplete = 0;
  for (const std::string& m : methods) {
    cfg.method = m == "pd"        ? control::Method::kPd
                 : m == "gravity" ? control::Method::kGravity
                                  : control::Method::kComplete;
    const sim::ExperimentResult r = sim::run_experiment(q_points, cfg);
    if (r.log.empty())
      return fail(m + ": " + r.message);
    if (!r.completed) {
      std::fprintf(stderr, "ffdrive-sim: %s: %s\n", m.c_str(), r.message.c_str());
      ++incomplete;
    }
    gains = r.gains;
    const std::string csv = out_dir + "/" + m + ".csv";
    if (!sim::write_csv(csv, r.log))
      return fail("cannot write " + csv);
    const sim::MethodMetrics mm = sim::compute_metrics(r.log, mcfg);
    double max_err = 0.0;
    for (double e : mm.max_abs_error_rad)
      max_err = std::max(max_err, e);
    std::printf("  %-8s max |e| %.5f rad, saturated ticks %zu, faults %zu -> %s\n", m.c_str(),
                max_err, mm.saturated_ticks, mm.faults, csv.c_str());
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
  if (!params_file.empty() && complete_it != all.end()) {
    // Copies: all grows below, which invalidates the iterators.
    const sim::MethodMetrics identified = complete_it->second;
    const bool have_gravity = gravity_it != all.end();
    const sim::MethodMetrics gravity = have_gravity ? gravity_it->second : sim::MethodMetrics{};
    std::vector<sim::ModelRun> runs;
    const robot::StdParams pi_true = robot::standard_parameters(plant_truth);
    for (const char* which : {"nominal", "truth"}) {
      sim::ExperimentConfig c2 = cfg;
      c2.method = control::Method::kComplete;
      c2.use_model_params = std::string(which) == "truth";
      c2.model_params = pi_true;
      const sim::ExperimentResult r = sim::run_experiment(q_points, c2);
      if (r.log.empty())
        return fail(std::string("complete_") + which + ": " + r.message);
      const std::string name = std::string("complete_") + which;
      const std::string csv = out_dir + "/" + name + ".csv";
      if (!sim::write_csv(csv, r.log))
        return fail("cannot write " + csv);
      const sim::MethodMetrics mm = sim::compute_metrics(r.log, mcfg);
      all.emplace_back(name, mm);
      runs.push_back({std::string(which) == "truth" ? "plant truth" : "nominal (CAD)", mm});
      std::printf("  %-16s Σ max |e| %.5f rad -> %s\n", name.c_str(), sim::sum_max_error_rad(mm),
                  csv.c_str());
    }
    runs.insert(runs.begin() + 1, sim::ModelRun{"identified", identified});
    if (have_gravity) {
      model_comparison = sim::model_comparison_markdown(gravity, runs);
      const double share = sim::improvement_share(sim::sum_max_error_rad(gravity),
                                                  sim::sum_max_error_rad(identified),
                                                  sim::sum_max_error_rad(runs.back().metrics));
      model_comparison +=
          std::string("Identified model: ") + (share >= 0.9 ? "reaches" : "does NOT reach") +
          " 90 % of the improvement that the true parameters give (" +
          [&] {
            char b[32];
            std::snprintf(b, sizeof b, "%.1f", 100.0 * share);
            return std::string(b);
          }() +
          " %). `pd`, `gravity` and `complete` above ran with the identified parameters from `" +
          std::filesystem::path(params_file).filename().string() +
          "`; the parameter tables list the CAD description, which the identified file "
          "replaces.\n";
      std::printf("  identified model: %.1f %% of the true-parameter improvement over gravity\n",
                  100.0 * share);
    }
  }
  if (!sim::write_metrics_json(out_dir + "/metrics.json", all, mcfg)) {
    return fail("cannot write " + out_dir + "/metrics.json");
  }
  sim::ReportInput rin;
  rin.methods = all;
  rin.plant = &plant_truth;
  rin.controller = &robot::nominal();
  rin.plant_config = cfg.plant;
  rin.metrics_config = mcfg;
  char notes[2048];
  std::snprintf(notes, sizeof notes,
                "- Command: `ffdrive-sim --seed %llu --payload-kg %.2f%s` (from `make demo`)\n"
                "- Path: %s from `%s`; %zu ticks of 1 ms (%.3f s of motion); S-curve v_max "
                "%.0f mm/s, a_max %.0f mm/s², j_max %.0f mm/s³\n"
                "- Peak joint speeds of the plan (rad/s): %.2f %.2f %.2f %.2f %.2f %.2f\n"
                "- Controller: %s scalar, PD gains Kp (N·m/rad) %.0f %.0f %.0f %.0f %.0f %.0f, "
                "Kd (N·m·s/rad) %.1f %.1f %.1f %.1f %.1f %.1f (placed at 8 Hz, ζ 0.9 on M(q₀))\n",
                static_cast<unsigned long long>(seed), payload_kg,
                scalar == sim::Scalar::kFloat ? "" : " --scalar double", joined.c_str(),
                std::filesystem::path(points_file).filename().c_str(), plan.stats.ticks,
                plan.stats.duration_s, plan_opt.v_max_m_s * 1e3, plan_opt.a_max_m_s2 * 1e3,
                plan_opt.j_max_m_s3() * 1e3, plan.stats.peak_qd_rad_s(0),
                plan.stats.peak_qd_rad_s(1), plan.stats.peak_qd_rad_s(2),
                plan.stats.peak_qd_rad_s(3), plan.stats.peak_qd_rad_s(4),
                plan.stats.peak_qd_rad_s(5), scalar == sim::Scalar::kFloat ? "float" : "double",
                gains.kp_Nm_per_rad(0), gains.kp_Nm_per_rad(1), gains.kp_Nm_per_rad(2),
                gains.kp_Nm_per_rad(3), gains.kp_Nm_per_rad(4), gains.kp_Nm_per_rad(5),
                gains.kd_Nms_per_rad(0), gains.kd_Nms_per_rad(1), gains.kd_Nms_per_rad(2),
                gains.kd_Nms_per_rad(3), gains.kd_Nms_per_rad(4), gains.kd_Nms_per_rad(5));
  rin.run_notes = notes;
  if (!params_file.empty()) {
    rin.run_notes +=
        "- Controller model: parameters from `" +
        std::filesystem::path(params_file).filename().string() + "` (" +
        ((model_set.flags & params::kFlagIdentified) != 0u ? "identified" : "nominal") +
        ", validated: CRC, layout, robot identity)\n";
  }
  rin.model_comparison = model_comparison;
  if (!sim::write_report(out_dir + "/report.md", rin)) {
    return fail("cannot write " + out_dir + "/report.md");
  }
  std::printf("ffdrive-sim: wrote %s/{metrics.json,report.md,*.csv}\n", out_dir.c_str());
  return incomplete == 0 ? 0 : 1;
}
