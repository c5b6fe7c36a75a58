// The experiment's metrics on synthetic logs with known answers (no plant involved).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "ffdrive/sim/log.hpp"
#include "ffdrive/sim/metrics.hpp"

namespace ffdrive::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// Smooth rest-to-rest move from t = 0.1 s to 0.6 s (smoothstep), amplitude per joint.
double smooth(double t) {
  const double s = std::clamp((t - 0.1) / 0.5, 0.0, 1.0);
  return s * s * (3.0 - 2.0 * s);
}

JointVec<double> amplitude() {
  JointVec<double> a;
  a << 0.5, -0.4, 0.3, 0.8, -0.6, 1.0;
  return a;
}

// Reference, measurement delayed by delay_s, after-stop tool and base signals added.
Log synthetic_log(double delay_s, double duration_s = 2.8) {
  Log log;
  const auto n = static_cast<int>(std::lround(duration_s / 1e-3));
  for (int k = 0; k <= n; ++k) {
    LogRow r;
    r.time_s = k * 1e-3;
    r.q_ref_rad = amplitude() * smooth(r.time_s);
    r.q_meas_rad = amplitude() * smooth(r.time_s - delay_s);
    // Tool: hanging still, gravity along -z of the tool frame: specific force +g on z.
    r.tool_gravity_m_s2 = Vec3<double>(0.0, 0.0, -9.81);
    r.tool_accel_m_s2 = Vec3<double>(0.0, 0.0, 9.81);
    log.push_back(r);
  }
  return log;
}

TEST(MetricsSynthetic, PureDelayOf7msGivesResponseLag7ms) {
  const MethodMetrics m = compute_metrics(synthetic_log(0.007));
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    EXPECT_NEAR(m.response_lag_ms[j], 7.0, 0.05) << "joint " << j + 1;  // task asks ±1
  }
  EXPECT_NEAR(m.mean_response_lag_ms, 7.0, 0.05);
  EXPECT_NEAR(m.start_s, 0.101, 1e-9);  // first tick whose reference moved
  EXPECT_NEAR(m.stop_s, 0.6, 1e-9);
  EXPECT_NEAR(m.after_stop_covered_s, 2.0, 1e-9);
}

TEST(MetricsSynthetic, NoDelayGivesZeroLagAndAStillJointGivesNull) {
  Log log = synthetic_log(0.0);
  for (auto& r : log) {
    r.q_ref_rad(2) = 0.3;  // joint 3 does not move
    r.q_meas_rad(2) = 0.3;
  }
  const MethodMetrics m = compute_metrics(log);
  EXPECT_NEAR(m.response_lag_ms[0], 0.0, 1e-9);
  EXPECT_TRUE(std::isnan(m.response_lag_ms[2]));
  EXPECT_NE(metrics_json({{"pd", m}}).find("\"response_lag_ms\": [0, 0, null"), std::string::npos);
}

TEST(MetricsSynthetic, ConstantErrorGivesKnownMaxAndRms) {
  Log log = synthetic_log(0.0);
  for (std::size_t i = 0; i < log.size(); ++i) {
    log[i].q_meas_rad(1) -= 0.002;                          // constant error on J2
    log[i].q_meas_rad(4) -= (i % 2 == 0) ? 0.003 : -0.003;  // ±3 mrad square on J5
    if (i == 300) {
      log[i].q_meas_rad(0) -= 0.01;  // one 10 mrad spike on J1 during the motion
    }
  }
  const MethodMetrics m = compute_metrics(log);
  EXPECT_NEAR(m.max_abs_error_rad[1], 0.002, 1e-12);
  EXPECT_NEAR(m.rms_error_rad[1], 0.002, 1e-12);
  EXPECT_NEAR(m.max_abs_error_rad[4], 0.003, 1e-12);
  EXPECT_NEAR(m.rms_error_rad[4], 0.003, 1e-12);
  EXPECT_NEAR(m.max_abs_error_rad[0], 0.01, 1e-12);
  EXPECT_NEAR(m.rms_error_rad[0], 0.01 / std::sqrt(500.0), 1e-6);  // one of 500 rows
  EXPECT_NEAR(m.max_abs_error_rad[2], 0.0, 1e-15);
}

TEST(MetricsSynthetic, TorqueTermsRmsOverTheMotion) {
  Log log = synthetic_log(0.0);
  for (std::size_t i = 0; i < log.size(); ++i) {
    log[i].tau_gravity_Nm(1) = 2.0;                                // constant
    log[i].tau_friction_Nm(3) = (i % 2 == 0) ? 1.5 : -1.5;         // square wave
    log[i].tau_command_Nm(1) = (i < 101 || i > 600) ? 50.0 : 3.0;  // large outside the motion
    log[i].tau_command_Nm(0) = 1000.0 * log[i].time_s;             // a 1000 N·m/s ramp
  }
  const MethodMetrics m = compute_metrics(log);
  EXPECT_NEAR(m.torque_rms_Nm.gravity[1], 2.0, 1e-12);
  EXPECT_NEAR(m.torque_rms_Nm.friction[3], 1.5, 1e-12);
  EXPECT_NEAR(m.torque_rms_Nm.command[1], 3.0, 1e-12);  // rows 101..600 only
  EXPECT_NEAR(m.torque_rms_Nm.pd[0], 0.0, 1e-15);
  EXPECT_NEAR(m.command_rate_rms_Nm_s[0], 1000.0, 1e-6);
  EXPECT_NE(metrics_json({{"gravity", m}}).find("\"torque_rms_Nm\": {\"pd\": ["),
            std::string::npos);
}

TEST(MetricsSynthetic, ToolJitterIsThePeakOfTheGravityRemovedAccelerationAfterStop) {
  Log log = synthetic_log(0.0);
  const double amp_x = 0.5 * kStandardGravity_m_s2;  // 0.5 g at 5 Hz, inside the 50 Hz band
  const double amp_y = 0.2 * kStandardGravity_m_s2;
  for (auto& r : log) {
    if (r.time_s > 0.6) {
      const double t = r.time_s - 0.6;
      r.tool_accel_m_s2(0) += amp_x * std::exp(-t / 0.5) * std::sin(2.0 * kPi * 5.0 * t);
      r.tool_accel_m_s2(1) += amp_y * std::sin(2.0 * kPi * 3.0 * t);
    } else if (r.time_s < 0.4) {
      r.tool_accel_m_s2(0) += 3.0 * kStandardGravity_m_s2;  // large, but long before the stop
    }
  }
  const MethodMetrics m = compute_metrics(log);
  // The 2nd-order Butterworth passes 3-5 Hz with |H| > 0.9999 at 50 Hz cutoff.
  // Decaying 5 Hz sine: the first crest (t ≈ 50 ms) is the largest, 0.5·e^-0.1 g.
  EXPECT_NEAR(m.tool_jitter_after_stop_g[0], 0.5 * std::exp(-0.1), 0.01);
  EXPECT_NEAR(m.tool_jitter_peak_after_stop_s[0], 0.05, 0.008);  // + the filter's delay
  EXPECT_NEAR(m.tool_jitter_after_stop_g[1], 0.2, 0.01);
  EXPECT_NEAR(m.tool_jitter_after_stop_g[2], 0.0, 1e-9);  // gravity removed exactly
}

TEST(MetricsSynthetic, BaseVibrationIsHighPassedMaxMeanAndVariance) {
  Log log = synthetic_log(0.0);
  const double b = 0.8;  // m/s² at 100 Hz: 10× the 10 Hz high-pass cutoff
  for (auto& r : log) {
    // Gravity offset and a slow sway are removed by the high-pass; the 100 Hz tone stays.
    r.base_accel_m_s2 = 9.81 + 0.3 * std::sin(2.0 * kPi * 0.5 * r.time_s) +
                        b * std::sin(2.0 * kPi * 100.0 * r.time_s + 0.3);
  }
  const MethodMetrics m = compute_metrics(log);
  const double gain = 1.0 / std::sqrt(1.0 + std::pow(10.0 / 100.0, 4));  // analog Butterworth
  EXPECT_NEAR(m.base_vibration.max, b * gain, 0.03 * b);
  EXPECT_NEAR(m.base_vibration.mean, 2.0 / kPi * b * gain, 0.03 * b);
  EXPECT_NEAR(m.base_vibration.variance, 0.5 * b * b * gain * gain, 0.03 * b * b);
}

TEST(MetricsSynthetic, SaturationTicksAndFaultEventsAreCounted) {
  Log log = synthetic_log(0.0);
  for (std::size_t i = 100; i < 130; ++i) {
    log[i].saturated[1] = true;
  }
  for (std::size_t i = 120; i < 140; ++i) {
    log[i].saturated[2] = true;
  }
  for (std::size_t i = 1000; i < 1010; ++i) {
    log[i].fault_code = 7;  // one event lasting 10 ticks
  }
  log[2000].fault_code = 3;  // a second event
  const MethodMetrics m = compute_metrics(log);
  EXPECT_EQ(m.saturated_ticks, 40U);  // union of 100..129 and 120..139
  EXPECT_EQ(m.saturated_ticks_per_joint[1], 30U);
  EXPECT_EQ(m.saturated_ticks_per_joint[2], 20U);
  EXPECT_EQ(m.faults, 2U);
}

TEST(MetricsSynthetic, ButterworthSectionsHaveUnitPassbandAndMinus3dBAtCutoff) {
  auto amplitude_at = [](Biquad f, double hz) {
    double peak = 0.0;
    for (int k = 0; k < 4000; ++k) {
      const double y = f.step(std::sin(2.0 * kPi * hz * k * 1e-3));
      if (k > 2000) {
        peak = std::max(peak, std::abs(y));
      }
    }
    return peak;
  };
  EXPECT_NEAR(Biquad::lowpass(50.0, 1000.0).dc_gain(), 1.0, 1e-12);
  EXPECT_NEAR(Biquad::highpass(10.0, 1000.0).dc_gain(), 0.0, 1e-12);
  EXPECT_NEAR(amplitude_at(Biquad::lowpass(50.0, 1000.0), 50.0), std::sqrt(0.5), 0.01);
  EXPECT_NEAR(amplitude_at(Biquad::highpass(10.0, 1000.0), 10.0), std::sqrt(0.5), 0.01);
  EXPECT_LT(amplitude_at(Biquad::lowpass(50.0, 1000.0), 400.0), 0.03);
}

TEST(MetricsSynthetic, JsonHasTheIssueShape) {
  const MethodMetrics m = compute_metrics(synthetic_log(0.007));
  const std::string s = metrics_json({{"pd", m}, {"gravity", m}, {"complete", m}});
  for (const char* key :
       {"\"methods\": {", "\"pd\": {", "\"gravity\": {", "\"complete\": {",
        "\"max_abs_error_rad\": [", "\"rms_error_rad\": [", "\"response_lag_ms\": [",
        "\"tool_jitter_after_stop_g\": {\"x\": ", "\"base_vibration\": {\"max\": ",
        "\"saturated_ticks\": ", "\"faults\": "}) {
    EXPECT_NE(s.find(key), std::string::npos) << key;
  }
  EXPECT_EQ(s.find("nan"), std::string::npos);
}

TEST(MetricsSynthetic, CsvHasOneRowPerTickAndTheSameBytesTwice) {
  const Log log = synthetic_log(0.003, 0.2);
  const std::string a = testing::TempDir() + "metrics_synth_a.csv";
  const std::string b = testing::TempDir() + "metrics_synth_b.csv";
  ASSERT_TRUE(write_csv(a, log));
  ASSERT_TRUE(write_csv(b, log));
  auto slurp = [](const std::string& p) {
    std::ifstream f(p, std::ios::binary);
    std::stringstream ss;
    ss << f.rdbuf();
    return ss.str();
  };
  const std::string ta = slurp(a);
  EXPECT_EQ(ta, slurp(b));
  std::istringstream lines(ta);
  std::string line;
  std::getline(lines, line);
  EXPECT_EQ(line, csv_header());
  const auto columns = std::count(line.begin(), line.end(), ',') + 1;
  std::size_t rows = 0;
  while (std::getline(lines, line)) {
    ++rows;
    EXPECT_EQ(std::count(line.begin(), line.end(), ',') + 1, columns);
  }
  EXPECT_EQ(rows, log.size());
  std::remove(a.c_str());
  std::remove(b.c_str());
}

}  // namespace
}  // namespace ffdrive::sim
