// The plant against the nominal dynamics (gravity cross-check with the RNEA of the robot
// description) and in a closed loop: a test-local joint PD (+ feedforward) law drives a smooth
// move, and the whole output pipeline (log, metrics, metrics.json, report.md, CSV bytes) runs.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <iostream>
#include <sstream>

#include "ffdrive/control/setup.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "ffdrive/sim/log.hpp"
#include "ffdrive/sim/metrics.hpp"
#include "ffdrive/sim/plant.hpp"
#include "ffdrive/sim/report.hpp"

namespace ffdrive::sim {
namespace {

constexpr double kTwoPi = 6.283185307179586;

JointVec<double> pose_a() {
  JointVec<double> q;
  q << 0.4, 0.3, 2.2, 0.3, 0.6, 0.2;
  return q;
}

JointVec<double> pose_b() {
  JointVec<double> q;
  q << -0.2, 0.6, 1.7, -0.4, 1.0, -0.5;
  return q;
}

TEST(PlantClosedLoop, HoldingTorqueEqualsTheNominalRneaGravity) {
  PlantConfig c;
  c.perturb = false;         // the plant is the nominal arm (3 kg payload, as nominal)
  c.compliant_base = false;  // gravity along the base z axis exactly
  Plant plant(c);
  const auto model = robot::make_rnea_model<double>(robot::nominal());
  robot::RneaData<double> data;
  for (const JointVec<double>& q0 : {pose_a(), pose_b()}) {
    plant.reset(q0);
    // The links sag by the gear deflection: G is evaluated where the links really are.
    const JointVec<double> g = robot::gravity(model, data, plant.sensors().q_link_true_rad);
    JointVec<double> hold_joint = plant.holding_motor_torque_Nm();
    for (Eigen::Index j = 0; j < 6; ++j) {
      hold_joint(j) *= robot::nominal().drives[static_cast<std::size_t>(j)].gear_ratio;
    }
    for (Eigen::Index j = 0; j < 6; ++j) {
      EXPECT_NEAR(hold_joint(j), g(j), 1e-9 + 1e-9 * std::abs(g(j))) << "joint " << j + 1;
    }
    EXPECT_GT(g.cwiseAbs().maxCoeff(), 5.0);  // N·m: a real load, not a trivial pose
  }
}

// Quintic rest-to-rest move from a to b over duration T, starting at t0.
struct Move {
  JointVec<double> a, b;
  double t0_s, duration_s;
  void at(double t, JointVec<double>& q, JointVec<double>& qd, JointVec<double>& qdd) const {
    const double s = std::clamp((t - t0_s) / duration_s, 0.0, 1.0);
    const double p = s * s * s * (10.0 + s * (-15.0 + 6.0 * s));
    const double v = 30.0 * s * s * (1.0 - s) * (1.0 - s) / duration_s;
    const double acc = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (duration_s * duration_s);
    q = a + (b - a) * p;
    qd = (b - a) * v;
    qdd = (b - a) * acc;
  }
};

enum class Law { kPd, kGravity, kComplete };

// Runs the move with a test-local law on the nominal model; returns the log.
Log run(Law law, double after_stop_s, std::uint64_t seed) {
  PlantConfig c;
  c.seed = seed;
  Plant plant(c);
  const robot::Description& nom = robot::nominal();
  const auto model = robot::make_rnea_model<double>(nom);
  robot::RneaData<double> data;
  const auto gains = control::place_gains<double>(nom, pose_a());
  const Move move{pose_a(), pose_b(), 0.05, 0.5};
  plant.reset(pose_a());
  JointVec<double> n;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    n(static_cast<Eigen::Index>(j)) = nom.drives[j].gear_ratio;
  }
  // Encoder unwrapping as the firmware does it (signed 32-bit differences).
  std::array<std::int64_t, kNumJoints> counts{};
  std::array<std::uint32_t, kNumJoints> last = plant.sensors().encoder_raw;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    counts[j] = static_cast<std::int32_t>(last[j]);
  }
  JointVec<double> q_prev = JointVec<double>::Zero();
  Log log;
  const int ticks = static_cast<int>(std::lround((0.05 + 0.5 + after_stop_s) / 1e-3));
  for (int k = 0; k <= ticks; ++k) {
    const PlantSensors& s = plant.sensors();
    LogRow row;
    record_plant(s, row);
    JointVec<double> q;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      counts[j] += static_cast<std::int32_t>(s.encoder_raw[j] - last[j]);
      last[j] = s.encoder_raw[j];
      q(static_cast<Eigen::Index>(j)) =
          static_cast<double>(counts[j]) * kTwoPi / plant.counts_per_joint_rev(j);
    }
    const JointVec<double> qd =
        k == 0 ? JointVec<double>::Zero() : JointVec<double>((q - q_prev) / 1e-3);
    q_prev = q;
    move.at(s.time_s, row.q_ref_rad, row.qd_ref_rad_s, row.qdd_ref_rad_s2);
    row.q_meas_rad = q;
    row.tau_pd_Nm = gains.kp_Nm_per_rad.cwiseProduct(row.q_ref_rad - q) +
                    gains.kd_Nms_per_rad.cwiseProduct(row.qd_ref_rad_s - qd);
    if (law != Law::kPd) {
      row.tau_gravity_Nm = robot::gravity(model, data, row.q_ref_rad);
    }
    if (law == Law::kComplete) {
      const JointVec<double> full =
          robot::inverse_dynamics(model, data, row.q_ref_rad, row.qd_ref_rad_s, row.qdd_ref_rad_s2);
      row.tau_inertial_Nm = full - row.tau_gravity_Nm;  // lumped: M q̈ + C q̇ + F here
    }
    row.tau_command_Nm = row.tau_pd_Nm + row.tau_gravity_Nm + row.tau_inertial_Nm;
    plant.set_motor_torque_command(row.tau_command_Nm.cwiseQuotient(n));
    log.push_back(row);
    plant.advance_1ms();
  }
  return log;
}

std::string slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

TEST(PlantClosedLoop, SmoothMoveIsTrackedAndThePipelineWritesEverything) {
  MetricsConfig mc;
  mc.after_stop_s = 0.6;  // shortened to keep the sanitizer run bounded
  std::vector<std::pair<std::string, MethodMetrics>> methods;
  const std::string dir = testing::TempDir();
  for (auto [name, law] : {std::pair{"pd", Law::kPd}, std::pair{"gravity", Law::kGravity},
                           std::pair{"complete", Law::kComplete}}) {
    const auto t0 = std::chrono::steady_clock::now();
    const Log log = run(law, 0.6, 5);
    const double wall_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // Real-time factor in closed loop, reported for docs/plant.md (not asserted: shared CPU).
    std::cout << name << ": plant time " << log.back().time_s << " s, real-time factor "
              << log.back().time_s / wall_s << "\n";
    const MethodMetrics m = compute_metrics(log, mc);
    methods.emplace_back(name, m);
    ASSERT_TRUE(write_csv(dir + "plant_cl_" + name + ".csv", log));
    // The move is 0.5 s, up to 0.8 rad: tracked within 50 mrad by any law, never faulted.
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      EXPECT_LT(m.max_abs_error_rad[j], 0.05) << name << " joint " << j + 1;
      EXPECT_TRUE(std::isfinite(m.response_lag_ms[j])) << name << " joint " << j + 1;
    }
    EXPECT_EQ(m.faults, 0U);
    EXPECT_NEAR(m.stop_s, 0.55, 1e-9);
    EXPECT_TRUE(std::isfinite(m.tool_jitter_after_stop_g[0]));
    EXPECT_GT(m.base_vibration.max, 0.0);
  }
  const auto& pd = methods[0].second;
  const auto& co = methods[2].second;
  // The model-based law tracks better on the big joints than PD alone (same gains).
  for (std::size_t j = 0; j < 3; ++j) {
    EXPECT_LT(co.max_abs_error_rad[j], pd.max_abs_error_rad[j]) << "joint " << j + 1;
  }
  ASSERT_TRUE(write_metrics_json(dir + "plant_cl_metrics.json", methods, mc));
  const std::string json = slurp(dir + "plant_cl_metrics.json");
  EXPECT_NE(json.find("\"complete\": {"), std::string::npos);
  ReportInput in;
  in.methods = methods;
  PlantConfig rc;
  rc.seed = 5;
  Plant reference_plant(rc);
  in.plant = &reference_plant.true_description();
  in.controller = &robot::nominal();
  in.plant_config = reference_plant.config();
  in.metrics_config = mc;
  in.run_notes = "Test run: quintic joint move, test-local laws.";
  ASSERT_TRUE(write_report(dir + "plant_cl_report.md", in));
  const std::string md = slurp(dir + "plant_cl_report.md");
  for (const char* key :
       {"## Beside the paper", "### Qualitative checks", "## What differs and why",
        "## Plant vs controller parameters", "## Definitions"}) {
    EXPECT_NE(md.find(key), std::string::npos) << key;
  }
  EXPECT_EQ(md.find("nan"), std::string::npos);
}

TEST(PlantClosedLoop, SameSeedGivesBitIdenticalCsv) {
  const std::string dir = testing::TempDir();
  ASSERT_TRUE(write_csv(dir + "plant_det_a.csv", run(Law::kComplete, 0.0, 9)));
  ASSERT_TRUE(write_csv(dir + "plant_det_b.csv", run(Law::kComplete, 0.0, 9)));
  ASSERT_TRUE(write_csv(dir + "plant_det_c.csv", run(Law::kComplete, 0.0, 10)));
  const std::string a = slurp(dir + "plant_det_a.csv");
  EXPECT_GT(a.size(), 100000U);
  EXPECT_EQ(a, slurp(dir + "plant_det_b.csv"));
  EXPECT_NE(a, slurp(dir + "plant_det_c.csv"));
}

}  // namespace
}  // namespace ffdrive::sim
