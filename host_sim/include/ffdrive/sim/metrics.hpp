#pragma once
// The experiment's measures (paper §4, Fig. 6–10), computed from a run's log (host only).
// Every definition is written out in docs/plant.md; the short form is beside each field.

#include <array>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "ffdrive/sim/log.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::sim {

inline constexpr double kStandardGravity_m_s2 = 9.80665;  // 1 g, for reporting in g

struct MetricsConfig {
  double tick_s = 1e-3;  // log period (one row per control tick)
  // Response lag: level crossed = lag_fraction of the reference's displacement lag_window_s
  // after the start; joints that move less than lag_min_displacement_rad get NaN (null).
  double lag_window_s = 0.1;
  double lag_fraction = 0.2;
  double lag_min_displacement_rad = 1e-4;
  double after_stop_s = 2.0;          // the paper's 2 s after the stop
  double tool_lowpass_Hz = 50.0;      // tool accelerations: 2nd-order Butterworth low-pass
  double base_highpass_Hz = 10.0;     // base: 2nd-order Butterworth high-pass (HF vibration)
  double motion_epsilon_rad = 1e-12;  // a reference change above this is motion
};

struct BaseVibration {
  double max = 0.0;       // max |a_hp|, m/s²
  double mean = 0.0;      // mean |a_hp|, m/s²
  double variance = 0.0;  // variance of a_hp, (m/s²)²
};

// RMS of each torque term of the command over the motion, joint side, N·m.
struct TorqueRms {
  std::array<double, kNumJoints> pd{}, gravity{}, inertial{}, coriolis{}, friction{}, command{};
};

struct MethodMetrics {
  std::array<double, kNumJoints> max_abs_error_rad{};  // max |q* − q_meas| from start to stop
  std::array<double, kNumJoints> rms_error_rad{};      // RMS of the same
  std::array<double, kNumJoints> response_lag_ms{};  // level-crossing lag at the start (NaN: none)
  std::array<double, kNumJoints> max_abs_error_after_stop_rad{};  // joint vibration after stop
  std::array<double, 3> tool_jitter_after_stop_g{};  // peak |low-passed linear accel| after stop
  std::array<double, 3> tool_jitter_peak_after_stop_s{};  // when that peak occurred
  BaseVibration base_vibration;     // high-passed base accel, from start to stop + after_stop_s
  std::size_t saturated_ticks = 0;  // ticks with at least one joint's current loop saturated
  std::array<std::size_t, kNumJoints> saturated_ticks_per_joint{};
  std::size_t faults = 0;             // fault events (rising edges of a nonzero fault_code)
  double start_s = 0.0;               // first tick whose reference differs from the first row's
  double stop_s = 0.0;                // last tick whose reference differs from its predecessor
  double after_stop_covered_s = 0.0;  // how much of the after-stop window the log holds
  double mean_response_lag_ms = 0.0;  // mean over the joints that have one
  TorqueRms torque_rms_Nm;            // what each term contributed, start to stop
  // RMS of the command's tick-to-tick change / T, start to the end of the after-stop window:
  // how hard the command shakes the structure.
  std::array<double, kNumJoints> command_rate_rms_Nm_s{};
};

MethodMetrics compute_metrics(const Log& log, const MetricsConfig& config = {});

// Second-order Butterworth sections (bilinear transform, pre-warped), Direct Form I, started in
// steady state on the first sample so a constant input gives no start transient.
class Biquad {
 public:
  static Biquad lowpass(double cutoff_Hz, double sample_Hz);
  static Biquad highpass(double cutoff_Hz, double sample_Hz);
  double step(double x);
  double dc_gain() const;

 private:
  double b0_ = 1, b1_ = 0, b2_ = 0, a1_ = 0, a2_ = 0;
  double x1_ = 0, x2_ = 0, y1_ = 0, y2_ = 0;
  bool started_ = false;
};

// The filtered signals the metrics use, one value per row.
std::vector<std::array<double, 3>> tool_linear_accel_filtered_m_s2(const Log& log,
                                                                   const MetricsConfig& config);
std::vector<double> base_accel_highpassed_m_s2(const Log& log, const MetricsConfig& config);

// Writes {"methods": {"<name>": M, ...}, "definitions": {...}}; NaN becomes null. Fixed
// formatting. Returns false when the file cannot be written.
bool write_metrics_json(const std::string& path,
                        const std::vector<std::pair<std::string, MethodMetrics>>& methods,
                        const MetricsConfig& config = {});
std::string metrics_json(const std::vector<std::pair<std::string, MethodMetrics>>& methods,
                         const MetricsConfig& config = {});

}  // namespace ffdrive::sim
