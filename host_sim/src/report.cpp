// report.md writer: every sentence that judges a result is chosen by the numbers.
#include "ffdrive/sim/report.hpp"

#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <limits>
#include <memory>

namespace ffdrive::sim {

namespace {

std::string fmt(const char* f, ...) __attribute__((format(printf, 1, 2)));
std::string fmt(const char* f, ...) {
  char buf[512];
  va_list ap;
  va_start(ap, f);
  std::vsnprintf(buf, sizeof buf, f, ap);
  va_end(ap);
  return buf;
}

// A number or "n/a" (NaN: not measurable in this run).
std::string num(double v, const char* f = "%.3g") {
  return std::isfinite(v) ? fmt(f, v) : "n/a";
}

std::string pct(double ratio) {
  return std::isfinite(ratio) ? fmt("%+.1f %%", 100.0 * ratio) : "n/a";
}

const MethodMetrics* find(const ReportInput& in, const char* name) {
  for (const auto& [n, m] : in.methods) {
    if (n == name) {
      return &m;
    }
  }
  return nullptr;
}

// The two payloads of a run: the plant's true one and the one the controller is told.
struct Payloads {
  bool known = false;  // both descriptions given
  robot::Payload plant, controller;
  bool differ = false;
};

Payloads payloads(const ReportInput& in) {
  Payloads p;
  if (in.plant == nullptr || in.controller == nullptr)
    return p;
  p.known = true;
  p.plant = robot::payload_of(*in.plant);
  p.controller =
      in.controller_payload != nullptr ? *in.controller_payload : robot::payload_of(*in.controller);
  p.differ =
      !in.controller_payload_lumped &&
      (std::abs(p.plant.mass_kg - p.controller.mass_kg) > 1e-9 ||
       (p.plant.com_m - p.controller.com_m).norm() > 1e-9 ||
       (p.plant.inertia_com_kgm2 - p.controller.inertia_com_kgm2).cwiseAbs().maxCoeff() > 1e-12);
  return p;
}

std::string payload_text(const robot::Payload& p) {
  return fmt("%.3g kg", p.mass_kg) +
         (p.mass_kg > 0.0 ? fmt(" at %.1f mm from the flange", 1e3 * p.com_m.norm()) : "");
}

// The report's opening lines: which payload the controller is told and which the plant carries.
void section_payload(std::string& r, const ReportInput& in) {
  const Payloads p = payloads(in);
  if (!p.known)
    return;
  if (in.controller_payload_lumped) {
    r += "Payload: the plant carries " + payload_text(p.plant) +
         "; the controller's model has its payload lumped into link 6 (a format-1 parameter "
         "file, no load data), so which payload it assumes is not known here.\n\n";
    return;
  }
  if (p.differ) {
    r += "**Payload mismatch: the controller is told " + payload_text(p.controller) +
         ", the plant carries " + payload_text(p.plant) +
         ".** Every model-based term (G, and for `complete` also M q̈ + C q̇) is computed for "
         "the wrong load; read the comparisons below as a mismatch study.\n\n";
  } else {
    r += "Payload: controller and plant both " + payload_text(p.plant) + ".\n\n";
  }
}

double rel_change(double to, double from) {
  return (std::isfinite(to) && std::isfinite(from) && from != 0.0)
             ? to / from - 1.0
             : std::numeric_limits<double>::quiet_NaN();
}

std::string joint_row(const char* label, const std::array<double, kNumJoints>& a, double scale,
                      const char* f) {
  std::string s = fmt("| %s |", label);
  for (double v : a) {
    s += " " + num(v * scale, f) + " |";
  }
  return s + "\n";
}

std::string joints_header(const char* first) {
  std::string s = fmt("| %s |", first);
  for (std::size_t j = 1; j <= kNumJoints; ++j) {
    s += fmt(" J%zu |", j);
  }
  s += "\n|---|";
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    s += "---:|";
  }
  return s + "\n";
}

void section_measures(std::string& r, const ReportInput& in) {
  r += "## Measured values, per method\n\n";
  for (const auto& [name, m] : in.methods) {
    r += fmt("### `%s`\n\n", name.c_str());
    r += joints_header("measure");
    r += joint_row("max \\|error\\| (mrad)", m.max_abs_error_rad, 1e3, "%.3f");
    r += joint_row("RMS error (mrad)", m.rms_error_rad, 1e3, "%.3f");
    r += joint_row("response lag at start (ms)", m.response_lag_ms, 1.0, "%.2f");
    r +=
        joint_row("max \\|error\\| after stop (mrad)", m.max_abs_error_after_stop_rad, 1e3, "%.3f");
    std::array<double, kNumJoints> sat{};
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      sat[j] = static_cast<double>(m.saturated_ticks_per_joint[j]);
    }
    r += joint_row("saturated ticks", sat, 1.0, "%.0f");
    const TorqueRms& t = m.torque_rms_Nm;
    r += joint_row("RMS τ command (N·m)", t.command, 1.0, "%.3g");
    r += joint_row("RMS τ PD (N·m)", t.pd, 1.0, "%.3g");
    r += joint_row("RMS τ gravity (N·m)", t.gravity, 1.0, "%.3g");
    r += joint_row("RMS τ inertial (N·m)", t.inertial, 1.0, "%.3g");
    r += joint_row("RMS τ Coriolis (N·m)", t.coriolis, 1.0, "%.3g");
    r += joint_row("RMS τ friction (N·m)", t.friction, 1.0, "%.3g");
    r += "\n";
    r += fmt("- motion from %.3f s to %.3f s; after-stop window covered: %.3f s\n", m.start_s,
             m.stop_s, m.after_stop_covered_s);
    r += "- tool jitter after stop (g): x " + num(m.tool_jitter_after_stop_g[0]) + ", y " +
         num(m.tool_jitter_after_stop_g[1]) + ", z " + num(m.tool_jitter_after_stop_g[2]) + "\n";
    r += "- base vibration (high-passed, m/s²): max " + num(m.base_vibration.max) + ", mean |a| " +
         num(m.base_vibration.mean) + ", variance " + num(m.base_vibration.variance) + "\n";
    r += fmt("- ticks with any joint saturated: %zu; fault events: %zu\n\n", m.saturated_ticks,
             m.faults);
  }
}

// One of the experiment's qualitative checks (docs/plant.md): text, and whether it holds.
struct Check {
  std::string what;
  std::string measured;
  bool holds;
};

void section_paper(std::string& r, const ReportInput& in, std::vector<Check>& checks) {
  const PaperNumbers paper;
  const MethodMetrics* pd = find(in, "pd");
  const MethodMetrics* gr = find(in, "gravity");
  const MethodMetrics* co = find(in, "complete");
  r += "## Beside the paper (complete vs gravity compensation)\n\n";
  if (!gr || !co) {
    r += "The run did not include both `gravity` and `complete`: no comparison.\n\n";
    return;
  }
  r += "| measure | paper | measured here |\n|---|---|---|\n";
  const double lag_gain = gr->mean_response_lag_ms - co->mean_response_lag_ms;
  r += fmt(
      "| response at start (mean lag, gravity − complete) | ≈ %.0f ms faster | %s ms "
      "(gravity %s ms, complete %s ms) |\n",
      paper.start_faster_ms, num(lag_gain, "%+.2f").c_str(),
      num(gr->mean_response_lag_ms, "%.2f").c_str(), num(co->mean_response_lag_ms, "%.2f").c_str());
  std::array<double, kNumJoints> ratio{};
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    ratio[j] = co->max_abs_error_rad[j] / gr->max_abs_error_rad[j];
  }
  std::string ratios;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    ratios += fmt("%sJ%zu %s", j ? ", " : "", j + 1, num(100.0 * ratio[j], "%.0f %%").c_str());
  }
  r += fmt("| max tracking error, complete / gravity | %.0f %% | %s |\n",
           100.0 * paper.max_error_ratio, ratios.c_str());
  if (pd) {
    std::string pr;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      pr +=
          fmt("%sJ%zu %s", j ? ", " : "", j + 1,
              num(100.0 * pd->max_abs_error_rad[j] / gr->max_abs_error_rad[j], "%.0f %%").c_str());
    }
    r += "| max tracking error, pd / gravity | about equal | " + pr + " |\n";
  }
  const char* axes = "xyz";
  for (std::size_t k = 0; k < 3; ++k) {
    r +=
        fmt("| tool jitter after stop, %c (gravity − complete) | %.2f g lower | %s g (gravity %s, "
            "complete %s) |\n",
            axes[k], paper.jitter_drop_g[k],
            num(gr->tool_jitter_after_stop_g[k] - co->tool_jitter_after_stop_g[k], "%+.3f").c_str(),
            num(gr->tool_jitter_after_stop_g[k], "%.3f").c_str(),
            num(co->tool_jitter_after_stop_g[k], "%.3f").c_str());
  }
  r += "| base HF vibration max | " + pct(paper.base_max_change) + " | " +
       pct(rel_change(co->base_vibration.max, gr->base_vibration.max)) + " |\n";
  r += "| base HF vibration mean | " + pct(paper.base_mean_change) + " | " +
       pct(rel_change(co->base_vibration.mean, gr->base_vibration.mean)) + " |\n";
  r += "| base HF vibration variance | " + pct(paper.base_variance_change) + " | " +
       pct(rel_change(co->base_vibration.variance, gr->base_vibration.variance)) + " |\n";
  std::string jv;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    jv += fmt("%sJ%zu %s", j ? ", " : "", j + 1,
              num(100.0 * co->max_abs_error_after_stop_rad[j] / gr->max_abs_error_after_stop_rad[j],
                  "%.0f %%")
                  .c_str());
  }
  r += "| joint vibration after stop, complete / gravity | < 20 % (read as a ratio) | " + jv +
       " |\n\n";

  // The experiment's qualitative checks (docs/plant.md).
  bool err_ok = true;
  std::string err_txt;
  for (std::size_t j = 0; j < 3; ++j) {
    err_ok = err_ok && std::isfinite(ratio[j]) && ratio[j] <= 0.40;
    err_txt += fmt("%sJ%zu %s", j ? ", " : "", j + 1, num(100.0 * ratio[j], "%.0f %%").c_str());
  }
  checks.push_back(
      {"`complete` max tracking error ≤ 40 % of `gravity`'s on joints 1–3", err_txt, err_ok});
  checks.push_back({"`complete` responds faster at the start (mean lag)",
                    num(co->mean_response_lag_ms, "%.2f") + " ms vs " +
                        num(gr->mean_response_lag_ms, "%.2f") + " ms",
                    std::isfinite(lag_gain) && lag_gain > 0.0});
  const double base_change = rel_change(co->base_vibration.max, gr->base_vibration.max);
  checks.push_back({"base vibration max lower under `complete` by at least half", pct(base_change),
                    std::isfinite(base_change) && base_change <= -0.5});
  if (pd) {
    bool within = true;
    std::string t;
    for (std::size_t j = 0; j < 3; ++j) {
      const double q = pd->max_abs_error_rad[j] / gr->max_abs_error_rad[j];
      within = within && std::isfinite(q) && std::abs(q - 1.0) <= 0.25;
      t += fmt("%sJ%zu %s", j ? ", " : "", j + 1, num(100.0 * q, "%.0f %%").c_str());
    }
    checks.push_back(
        {"`pd` and `gravity` max tracking error within ±25 % (joints 1–3)", t, within});
  }
  r += "### Qualitative checks\n\n| check | measured | holds |\n|---|---|---|\n";
  for (const Check& c : checks) {
    r += "| " + c.what + " | " + c.measured + " | " + (c.holds ? "yes" : "**no**") + " |\n";
  }
  r += "\n";
}

void section_why(std::string& r, const ReportInput& in, const std::vector<Check>& checks) {
  const MethodMetrics* gr = find(in, "gravity");
  const MethodMetrics* co = find(in, "complete");
  r += "## What differs and why\n\n";
  r += "Statements below are chosen by the measured numbers; causes marked *(possible)* are "
       "consistent with the data but not isolated by a separate run.\n\n";
  bool any_failed = false;
  for (const Check& c : checks) {
    any_failed = any_failed || !c.holds;
  }
  if (!checks.empty() && !any_failed) {
    r += "- Every qualitative check holds in this run.\n";
  }
  if (gr && co) {
    const std::size_t sat = co->saturated_ticks + gr->saturated_ticks;
    if (sat > 0) {
      r +=
          fmt("- The current loops saturated (gravity %zu ticks, complete %zu ticks): while a "
              "joint is at its peak torque the extra feedforward cannot act, which caps the "
              "gain of `complete` on that joint (the paper notes the torque is \"obviously not "
              "enough\" near p7 and p8).\n",
              gr->saturated_ticks, co->saturated_ticks);
    } else {
      r += "- No current loop saturated under `gravity` or `complete`.\n";
    }
    const double lag_gain = gr->mean_response_lag_ms - co->mean_response_lag_ms;
    if (std::isfinite(lag_gain)) {
      if (lag_gain > 0.0 && lag_gain < 5.0) {
        r +=
            fmt("- `complete` starts %.2f ms sooner on average, less than the paper's ≈ 5 ms. "
                "*(possible)* The plant's current loop is fast (bandwidth in the robot "
                "description) and the PD gains act on a 1 ms tick, so the lag left for the "
                "feedforward to remove is small; the paper's drives were not described.\n",
                lag_gain);
      } else if (lag_gain >= 5.0) {
        r += fmt("- `complete` starts %.2f ms sooner on average (paper ≈ 5 ms).\n", lag_gain);
      } else {
        r += fmt("- `complete` does not start sooner here (difference %.2f ms).\n", lag_gain);
      }
    }
    // Where the after-stop peaks are: the arm's own deceleration just after the reference
    // stopped (it lags), or a later ringing.
    double latest = 0.0;
    std::string when;
    for (std::size_t k = 0; k < 3; ++k) {
      latest = std::max(latest, std::max(gr->tool_jitter_peak_after_stop_s[k],
                                         co->tool_jitter_peak_after_stop_s[k]));
      when += fmt("%s%c %s / %s ms", k ? ", " : "", "xyz"[k],
                  num(1e3 * gr->tool_jitter_peak_after_stop_s[k], "%.0f").c_str(),
                  num(1e3 * co->tool_jitter_peak_after_stop_s[k], "%.0f").c_str());
    }
    if (std::isfinite(latest)) {
      r += "- Tool peaks after the stop occur at (gravity / complete) " + when +
           (latest <= 0.06 ? std::string(" after it: all within the first 60 ms, consistent with "
                                         "the arm still decelerating behind the reference (its "
                                         "response lag) and the first swing of the gear and "
                                         "mount modes, seen through the 50 Hz low-pass; nothing "
                                         "later in the window is larger.\n")
                           : std::string(" after it.\n"));
    }
    // Joints failing the 40 % check, with their saturation: saturation is named as a cause
    // only for joints that did saturate.
    std::string fails;
    bool any_saturated = false;
    bool any_unsaturated = false;
    for (std::size_t j = 0; j < 3; ++j) {
      const double ratio = co->max_abs_error_rad[j] / gr->max_abs_error_rad[j];
      if (!(ratio <= 0.40)) {
        const std::size_t sat_j =
            co->saturated_ticks_per_joint[j] + gr->saturated_ticks_per_joint[j];
        (sat_j > 0 ? any_saturated : any_unsaturated) = true;
        fails += fmt("%sJ%zu at %s (saturated %zu ticks under `complete`, %zu under `gravity`)",
                     fails.empty() ? "" : "; ", j + 1, num(100.0 * ratio, "%.0f %%").c_str(),
                     co->saturated_ticks_per_joint[j], gr->saturated_ticks_per_joint[j]);
      }
    }
    if (!fails.empty()) {
      r += "- The 40 % error target is missed on " + fails + ".";
      const Payloads p = payloads(in);
      if (p.differ) {
        r += " The controller's payload (" + payload_text(p.controller) + ") is not the plant's (" +
             payload_text(p.plant) +
             "): its feedforward pushes the arm with the wrong load's gravity and inertia, an "
             "error `gravity` makes in G alone and `complete` also in every acceleration.";
      }
      if (any_saturated) {
        r += " *(possible)* Where a joint saturates the feedforward is cut off exactly when it "
             "matters.";
      }
      r += any_unsaturated ? (any_saturated ? " On the joints that did not saturate, the "
                                            : " None of these joints saturated: the ")
                           : " Elsewhere the ";
      r += "feedforward's model error (tolerances below, rigid model of an elastic arm" +
           std::string(p.differ ? ", the payload" : "") + ") bounds what it can remove.\n";
    }
    const double base_change = rel_change(co->base_vibration.max, gr->base_vibration.max);
    if (std::isfinite(base_change) && base_change > -0.5) {
      double rate_co = 0.0;
      double rate_gr = 0.0;
      for (std::size_t j = 0; j < 3; ++j) {
        rate_co += co->command_rate_rms_Nm_s[j] / 3.0;
        rate_gr += gr->command_rate_rms_Nm_s[j] / 3.0;
      }
      r +=
          fmt("- Base HF vibration max changes by %s, not −52 %%. The command's RMS rate of "
              "change on J1–J3 is %.0f N·m/s under `complete` vs %.0f under `gravity`",
              pct(base_change).c_str(), rate_co, rate_gr);
      r += rate_co > rate_gr
               ? ": the command changes faster under `complete`. *(possible)* It applies the "
                 "inertial torque up front, so the arm accelerates sooner and harder and the "
                 "mount feels a sharper reaction; the paper's drives and mount are not "
                 "described, so their balance may differ.\n"
               : ". *(possible)* The mount responds to the reaction of the motion itself, which "
                 "is nearly the same under both methods.\n";
    }
    bool jitter_small = true;
    for (std::size_t k = 0; k < 3; ++k) {
      jitter_small = jitter_small && std::isfinite(gr->tool_jitter_after_stop_g[k]) &&
                     gr->tool_jitter_after_stop_g[k] < 0.5;
    }
    if (jitter_small) {
      r += "- The tool jitter after the stop stays below 0.5 g per axis even under `gravity`, so "
           "differences of 0.55–1.5 g as in the paper cannot occur here. *(possible)* The "
           "simulated arm is stiffer or better damped than the paper's, or the paper's filter "
           "and stop conditions differ (its filter is not stated; ours is in the definitions).\n";
    }
  }
  const MethodMetrics* pd = find(in, "pd");
  if (gr && pd) {
    // How much of the command gravity is, and what PD alone made of it.
    std::string share;
    double worst_ratio = 0.0;
    for (std::size_t j = 1; j < 3; ++j) {
      const double sh = gr->torque_rms_Nm.gravity[j] / gr->torque_rms_Nm.command[j];
      const double ratio = pd->max_abs_error_rad[j] / gr->max_abs_error_rad[j];
      worst_ratio = std::max(worst_ratio, std::isfinite(ratio) ? ratio : 0.0);
      share +=
          fmt("%sJ%zu: G is %s of the RMS command, pd/gravity max error %s", j > 1 ? "; " : "",
              j + 1, num(100.0 * sh, "%.0f %%").c_str(), num(100.0 * ratio, "%.0f %%").c_str());
    }
    if (worst_ratio > 1.25) {
      r += "- `pd` tracks worse than `gravity` on the gravity-loaded joints (" + share +
           "): without G(q*) the PD loop must build the holding torque out of tracking error. "
           "The paper found the two about equal at high speed, where inertia dominates; here "
           "gravity is still a large part of the torque. *(possible)* A lighter arm relative to "
           "its acceleration, or stiffer gains, on the paper's robot.\n";
    } else {
      r += "- `pd` and `gravity` track alike on joints 2–3 (" + share + ").\n";
    }
  }
  if (co) {
    std::string fr;
    bool any = false;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const double sh = co->torque_rms_Nm.friction[j] / co->torque_rms_Nm.command[j];
      any = any || (std::isfinite(sh) && sh > 0.0);
      fr += fmt("%sJ%zu %s", j ? ", " : "", j + 1, num(100.0 * sh, "%.0f %%").c_str());
    }
    if (any) {
      r += "- Friction feedforward under `complete`, RMS share of the command: " + fr +
           " (the paper: friction can be 30–40 % of the drive torque).\n";
    }
  }
  r += "- The plant is not the controller's model: its parameters are drawn within the "
       "tolerances below (seeded), it has elastic gears, motor-side friction, a current-loop lag "
       "and a compliant base that the rigid feedforward model does not contain. Feedforward "
       "errors from these remain for the PD loop.\n";
  r += "- The encoder is on the motor side: it does not see the gear deflection (link sag "
       "and link vibration reach it only through the rotor), as on the paper's robot; the "
       "tracking error is the motor-side one the paper plotted.\n\n";
}

void section_params(std::string& r, const ReportInput& in) {
  r += "## Plant vs controller parameters\n\n";
  if (!in.plant || !in.controller) {
    r += "(not given)\n\n";
    return;
  }
  const robot::Description& p = *in.plant;
  const robot::Description& c = *in.controller;
  r += "| link | mass plant / controller (kg) | Δmass | COM offset (mm) | inertia trace ratio |\n"
       "|---|---|---:|---:|---:|\n";
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto& lp = p.links[j];
    const auto& lc = c.links[j];
    r += fmt("| %zu | %.3f / %.3f | %+.1f %% | %.1f | %.3f |\n", j + 1, lp.mass_kg, lc.mass_kg,
             100.0 * (lp.mass_kg / lc.mass_kg - 1.0), 1e3 * (lp.com_m - lc.com_m).norm(),
             lp.inertia_com_kgm2.trace() / lc.inertia_com_kgm2.trace());
  }
  const double controller_kg =
      in.controller_payload != nullptr ? in.controller_payload->mass_kg : c.payload_kg;
  if (in.controller_payload_lumped)
    r += fmt("\nPayload: plant %.2f kg, controller lumped into link 6 (no load data).\n\n",
             p.payload_kg);
  else
    r +=
        fmt("\nPayload: plant %.2f kg, controller %.2f kg (load data, beside the arm's "
            "parameters).\n\n",
            p.payload_kg, controller_kg);
  r += "| joint | N | rotor J_m plant / ctrl (kg·m²) | Coulomb (N·m) | viscous (N·m·s/rad) | "
       "Stribeck (N·m) | gear stiffness plant (N·m/rad) | peak joint torque (N·m) |\n"
       "|---|---:|---|---|---|---|---:|---:|\n";
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto& dp = p.drives[j];
    const auto& dc = c.drives[j];
    r +=
        fmt("| %zu | %.0f | %.3g / %.3g | %.3g / %.3g | %.3g / %.3g | %.3g / %.3g | %.0f | "
            "%.1f |\n",
            j + 1, dp.gear_ratio, dp.rotor_inertia_kgm2, dc.rotor_inertia_kgm2, dp.coulomb_Nm,
            dc.coulomb_Nm, dp.viscous_Nms_per_rad, dc.viscous_Nms_per_rad, dp.stribeck_Nm,
            dc.stribeck_Nm, dp.gear_stiffness_Nm_per_rad, dp.peak_joint_torque_Nm());
  }
  const PlantConfig& pc = in.plant_config;
  const Tolerances& t = pc.tolerances;
  r +=
      fmt("\nThe controller's model is rigid (no gear stiffness). Plant tolerances (uniform, "
          "seed %llu%s): masses ±%.0f %%, COM ±%.0f mm per axis, inertias ±%.0f %%, friction "
          "±%.0f %%, rotor inertia ±%.0f %%, gear stiffness and damping ±%.0f %%.\n\n",
          static_cast<unsigned long long>(pc.seed), pc.perturb ? "" : ", perturbation OFF",
          100.0 * t.mass_frac, 1e3 * t.com_m, 100.0 * t.inertia_frac, 100.0 * t.friction_frac,
          100.0 * t.rotor_inertia_frac, 100.0 * t.stiffness_frac);
  const BaseMount& b = pc.base;
  r +=
      fmt("Base mount: %s, %.1f kg pedestal, %.3g N/m and %.3g N·m/rad per axis. Sensors: tool "
          "accelerometer noise %.3g m/s² rms per axis, base %.3g m/s² rms%s.\n\n",
          pc.compliant_base ? "compliant" : "rigid", b.mass_kg, b.stiffness_N_per_m,
          b.stiffness_Nm_per_rad, pc.tool_accel_noise_m_s2, pc.base_accel_noise_m_s2,
          pc.sensor_noise ? "" : " (noise OFF)");
}

void section_definitions(std::string& r, const MetricsConfig& m) {
  r += "## Definitions\n\n";
  r += "- error = q* − q_meas, with q_meas from the motor encoder divided by the gear ratio; max "
       "and RMS from the start of motion (first tick whose reference moved) to the stop (last "
       "tick whose reference changed).\n";
  r +=
      fmt("- response lag: per joint, L = %.0f %% of the reference's displacement %.0f ms after "
          "the start; lag = (time the measured angle first reaches L) − (time the reference "
          "reaches L), both linearly interpolated between ticks. Joints moving less than %.3g "
          "rad in that window have none (n/a).\n",
          100.0 * m.lag_fraction, 1e3 * m.lag_window_s, m.lag_min_displacement_rad);
  r +=
      fmt("- tool jitter after stop: specific force + gravity (tool frame) = linear "
          "acceleration, 2nd-order Butterworth low-pass at %.0f Hz (causal), peak |a| per axis "
          "in the %.1f s after the stop, in g (9.80665 m/s²).\n",
          m.tool_lowpass_Hz, m.after_stop_s);
  r +=
      fmt("- base vibration: base accelerometer through a 2nd-order Butterworth high-pass at "
          "%.0f Hz (the paper did not low-pass it); max |a|, mean |a| and variance from the "
          "start to the end of the after-stop window.\n",
          m.base_highpass_Hz);
  r += "- joint vibration after stop: max |error| in the after-stop window.\n\n";
}

}  // namespace

std::string report_markdown(const ReportInput& in) {
  std::string r = "# ffdrive: the paper's experiment on the simulated arm\n\n";
  section_payload(r, in);  // first: a payload mismatch changes how everything below reads
  if (!in.run_notes.empty()) {
    r += in.run_notes + "\n\n";
  }
  std::vector<Check> checks;
  section_paper(r, in, checks);
  section_why(r, in, checks);
  section_measures(r, in);
  section_params(r, in);
  if (!in.model_comparison.empty()) {
    r += in.model_comparison + "\n";
  }
  section_definitions(r, in.metrics_config);
  r += "Plots: `encoders_start.png` (Fig. 6), `tracking_error.png` (Fig. 7), `tool_accel.png` "
       "(Fig. 8), `tool_accel_after_stop.png` (Fig. 9), `base_accel.png` (Fig. 10), made by "
       "`scripts/plot_report.py` from the CSVs.\n";
  if (!in.record.command.empty()) {
    r += "\n" + run_record_markdown(in.record);
  }
  return r;
}

bool write_report(const std::string& path, const ReportInput& in) {
  struct Closer {
    void operator()(std::FILE* f) const { std::fclose(f); }
  };
  std::unique_ptr<std::FILE, Closer> f(std::fopen(path.c_str(), "wb"));
  if (!f) {
    return false;
  }
  const std::string s = report_markdown(in);
  return std::fputs(s.c_str(), f.get()) >= 0;
}

}  // namespace ffdrive::sim
