#pragma once
// report.md: the experiment's measured values beside the paper's (its §4, Fig. 6–10), the
// experiment's qualitative checks (docs/plant.md), plant vs controller parameters and what
// differs and why, all generated from the numbers (host only).

#include <string>
#include <utility>
#include <vector>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/payload.hpp"
#include "ffdrive/sim/metrics.hpp"
#include "ffdrive/sim/plant.hpp"
#include "ffdrive/sim/run_record.hpp"

namespace ffdrive::sim {

struct ReportInput {
  // Measured metrics per method; the names "pd", "gravity", "complete" are compared.
  std::vector<std::pair<std::string, MethodMetrics>> methods;
  const robot::Description* plant = nullptr;       // the plant's true parameters (and payload)
  const robot::Description* controller = nullptr;  // the controller's model parameters
  // The controller's payload (load data); nullptr: the controller description's payload. The
  // report opens with it when it is not the plant's.
  const robot::Payload* controller_payload = nullptr;
  // The controller's model has a payload lumped into link 6 (a format-1 parameter file): it has
  // no load data, and the report says so instead of comparing payloads.
  bool controller_payload_lumped = false;
  PlantConfig plant_config;
  MetricsConfig metrics_config;
  std::string run_notes;  // markdown from the program: path, planner, gains, seed, sources
  // Markdown section from the program comparing controller models (nominal / identified / plant
  // truth, docs/identification.md §7); placed after the parameter tables when non-empty.
  std::string model_comparison;
  // The command, commit, inputs and files of the run (the report's last section, "Reproduce this
  // run"); left out when record.command is empty.
  RunRecord record;
};

std::string report_markdown(const ReportInput& in);
bool write_report(const std::string& path, const ReportInput& in);

// The paper's numbers (its §4 experiment, Fig. 6–10) the report compares against.
struct PaperNumbers {
  double start_faster_ms = 5.0;                 // complete responds ≈ 5 ms sooner than gravity
  double max_error_ratio = 0.40;                // complete's max error = 40 % of gravity's
  double jitter_drop_g[3] = {0.75, 0.55, 1.5};  // gravity − complete, after stop
  double base_max_change = -0.5192;             // complete vs gravity, relative
  double base_mean_change = -0.2137;
  double base_variance_change = -0.3701;
  double joint_vibration_ratio = 0.20;  // "each joint vibration is less than 20 %"
};

}  // namespace ffdrive::sim
