// The payload as load data on the gate path (the experiment of experiment_gate_test.cpp, seed
// 1, on the Simbody plant): with the plant carrying no payload and the controller told so,
// `complete` beats `gravity` on the max tracking error of joints 1-3, as it does at 3 kg. With
// the controller left at the nominal 3 kg on the empty arm (the mismatch the load data removes)
// `complete` is the worse of the two, and the report says so first.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>

#include "ffdrive/sim/experiment.hpp"
#include "ffdrive/sim/metrics.hpp"
#include "ffdrive/sim/planner.hpp"
#include "ffdrive/sim/plant.hpp"
#include "ffdrive/sim/report.hpp"
#include "ffdrive/sim/teach_points.hpp"

using namespace ffdrive;

namespace {

const std::vector<JointVec<double>>& gate() {
  static const std::vector<JointVec<double>> q = [] {
    sim::TeachPoints pts;
    EXPECT_TRUE(sim::load_teach_points(sim::default_gate_points_file(), pts).ok());
    std::vector<JointVec<double>> out;
    const sim::PlanResult r = sim::plan_path(pts, sim::default_gate_path(), {}, out);
    EXPECT_TRUE(r.ok()) << r.message;
    return out;
  }();
  return q;
}

sim::MethodMetrics run(control::Method m, double plant_kg, double controller_kg) {
  sim::ExperimentConfig cfg;
  cfg.method = m;
  cfg.plant.seed = 1;
  cfg.plant.payload_kg = plant_kg;
  cfg.controller_payload = sim::payload_from_mass(controller_kg);
  const sim::ExperimentResult r = sim::run_experiment(gate(), cfg);
  EXPECT_TRUE(r.completed) << control::to_string(m) << ": " << r.message;
  return sim::compute_metrics(r.log);
}

}  // namespace

TEST(PayloadGate, CompleteBeatsGravityOnTheEmptyArmWhenTheControllerIsToldSo) {
  const sim::MethodMetrics g = run(control::Method::kGravity, 0.0, 0.0);
  const sim::MethodMetrics c = run(control::Method::kComplete, 0.0, 0.0);
  // The same empty arm with the controller left at the nominal 3 kg (the state before the
  // payload was load data).
  const sim::MethodMetrics gw = run(control::Method::kGravity, 0.0, 3.0);
  const sim::MethodMetrics wrong = run(control::Method::kComplete, 0.0, 3.0);
  std::printf("plant 0 kg, max |error| per joint (mrad):\n");
  auto row = [](const char* label, const sim::MethodMetrics& m) {
    std::printf("  %-26s", label);
    for (double e : m.max_abs_error_rad)
      std::printf(" %7.2f", 1e3 * e);
    std::printf("\n");
  };
  row("gravity, told 0 kg", g);
  row("complete, told 0 kg", c);
  row("gravity, told 3 kg", gw);
  row("complete, told 3 kg", wrong);
  for (std::size_t j = 0; j < 3; ++j) {
    std::printf("told 0 kg: J%zu complete / gravity max error %.0f %%\n", j + 1,
                100.0 * c.max_abs_error_rad[j] / g.max_abs_error_rad[j]);
    EXPECT_LT(c.max_abs_error_rad[j], g.max_abs_error_rad[j]) << "joint " << j + 1;
  }
  EXPECT_EQ(c.faults, 0u);
  EXPECT_EQ(g.faults, 0u);
  // Told the wrong payload, complete's worst joint error is several times gravity's (J4 near
  // p7/p8, where the 3 kg it believes in would need the most torque); told the right one, it
  // is below gravity's on every joint of the arm.
  auto worst = [](const sim::MethodMetrics& m) {
    return *std::max_element(m.max_abs_error_rad.begin(), m.max_abs_error_rad.end());
  };
  EXPECT_GT(worst(wrong), 3.0 * worst(gw));
  EXPECT_LT(worst(c), worst(g));
  for (std::size_t j = 0; j < 3; ++j)
    EXPECT_LT(c.max_abs_error_rad[j], wrong.max_abs_error_rad[j]) << "joint " << j + 1;

  // The report opens with the mismatch, both values.
  sim::PlantConfig pc;
  pc.payload_kg = 0.0;
  const robot::Description plant = sim::perturbed_description(robot::nominal(), pc);
  const robot::Payload told = sim::payload_from_mass(3.0);
  sim::ReportInput in;
  in.methods = {{"gravity", g}, {"complete", wrong}};
  in.plant = &plant;
  in.controller = &robot::nominal();
  in.controller_payload = &told;
  in.plant_config = pc;
  const std::string md = sim::report_markdown(in);
  const std::string opening = md.substr(0, md.find("## "));
  EXPECT_NE(opening.find("Payload mismatch"), std::string::npos) << opening;
  EXPECT_NE(opening.find("told 3 kg"), std::string::npos) << opening;
  EXPECT_NE(opening.find("carries 0 kg"), std::string::npos) << opening;
}
