// The experiment's measures from a run's log (definitions in docs/plant.md).
#include "ffdrive/sim/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>

namespace ffdrive::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kSqrt2 = 1.41421356237309504880;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

Eigen::Index ix(std::size_t j) {
  return static_cast<Eigen::Index>(j);
}

// Index of the first row whose reference differs from row 0 (the start of motion), and of the
// last row whose reference differs from its predecessor (the stop). Both log.size() if none.
std::pair<std::size_t, std::size_t> motion_span(const Log& log, double eps) {
  const std::size_t n = log.size();
  std::size_t start = n;
  std::size_t stop = n;
  for (std::size_t i = 1; i < n; ++i) {
    if (((log[i].q_ref_rad - log[0].q_ref_rad).cwiseAbs().maxCoeff() > eps) && start == n) {
      start = i;
    }
    if ((log[i].q_ref_rad - log[i - 1].q_ref_rad).cwiseAbs().maxCoeff() > eps) {
      stop = i;
    }
  }
  return {start, stop};
}

// Time at which s·(x(t) − x0) first reaches level, searching rows [from, n), linearly
// interpolated between ticks; NaN if never.
template <typename Get>
double first_crossing_s(const Log& log, std::size_t from, double x0, double sign, double level,
                        Get get) {
  double prev = 0.0;
  for (std::size_t i = from; i < log.size(); ++i) {
    const double d = sign * (get(log[i]) - x0);
    if (d >= level) {
      if (i == from) {
        return log[i].time_s;
      }
      const double frac = (level - prev) / (d - prev);
      return log[i - 1].time_s + frac * (log[i].time_s - log[i - 1].time_s);
    }
    prev = d;
  }
  return kNaN;
}

}  // namespace

Biquad Biquad::lowpass(double cutoff_Hz, double sample_Hz) {
  const double k = std::tan(kPi * cutoff_Hz / sample_Hz);
  const double norm = 1.0 / (1.0 + kSqrt2 * k + k * k);
  Biquad b;
  b.b0_ = k * k * norm;
  b.b1_ = 2.0 * b.b0_;
  b.b2_ = b.b0_;
  b.a1_ = 2.0 * (k * k - 1.0) * norm;
  b.a2_ = (1.0 - kSqrt2 * k + k * k) * norm;
  return b;
}

Biquad Biquad::highpass(double cutoff_Hz, double sample_Hz) {
  const double k = std::tan(kPi * cutoff_Hz / sample_Hz);
  const double norm = 1.0 / (1.0 + kSqrt2 * k + k * k);
  Biquad b;
  b.b0_ = norm;
  b.b1_ = -2.0 * norm;
  b.b2_ = norm;
  b.a1_ = 2.0 * (k * k - 1.0) * norm;
  b.a2_ = (1.0 - kSqrt2 * k + k * k) * norm;
  return b;
}

double Biquad::dc_gain() const {
  return (b0_ + b1_ + b2_) / (1.0 + a1_ + a2_);
}

double Biquad::step(double x) {
  if (!started_) {
    // Steady state for a constant input x: no start transient.
    x1_ = x2_ = x;
    y1_ = y2_ = dc_gain() * x;
    started_ = true;
  }
  const double y = b0_ * x + b1_ * x1_ + b2_ * x2_ - a1_ * y1_ - a2_ * y2_;
  x2_ = x1_;
  x1_ = x;
  y2_ = y1_;
  y1_ = y;
  return y;
}

std::vector<std::array<double, 3>> tool_linear_accel_filtered_m_s2(const Log& log,
                                                                   const MetricsConfig& config) {
  std::array<Biquad, 3> f;
  for (auto& b : f) {
    b = Biquad::lowpass(config.tool_lowpass_Hz, 1.0 / config.tick_s);
  }
  std::vector<std::array<double, 3>> out(log.size());
  for (std::size_t i = 0; i < log.size(); ++i) {
    // Specific force + gravity (tool frame) = linear acceleration of the tool point.
    const Vec3<double> a = log[i].tool_accel_m_s2 + log[i].tool_gravity_m_s2;
    for (int k = 0; k < 3; ++k) {
      out[i][static_cast<std::size_t>(k)] = f[static_cast<std::size_t>(k)].step(a(k));
    }
  }
  return out;
}

std::vector<double> base_accel_highpassed_m_s2(const Log& log, const MetricsConfig& config) {
  Biquad f = Biquad::highpass(config.base_highpass_Hz, 1.0 / config.tick_s);
  std::vector<double> out(log.size());
  for (std::size_t i = 0; i < log.size(); ++i) {
    out[i] = f.step(log[i].base_accel_m_s2);
  }
  return out;
}

MethodMetrics compute_metrics(const Log& log, const MetricsConfig& config) {
  MethodMetrics m;
  m.response_lag_ms.fill(kNaN);
  m.tool_jitter_after_stop_g.fill(kNaN);
  m.tool_jitter_peak_after_stop_s.fill(kNaN);
  const std::size_t n = log.size();
  if (n < 2) {
    return m;
  }
  const auto [start, stop] = motion_span(log, config.motion_epsilon_rad);
  if (start >= n) {
    return m;  // no motion: nothing to measure
  }
  m.start_s = log[start].time_s;
  m.stop_s = log[stop].time_s;

  // Tracking error over the motion, start to stop inclusive.
  std::array<double, kNumJoints> sum_sq{};
  for (std::size_t i = start; i <= stop; ++i) {
    const JointVec<double> e = log[i].q_ref_rad - log[i].q_meas_rad;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      m.max_abs_error_rad[j] = std::max(m.max_abs_error_rad[j], std::abs(e(ix(j))));
      sum_sq[j] += e(ix(j)) * e(ix(j));
    }
  }
  const double count = static_cast<double>(stop - start + 1);
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    m.rms_error_rad[j] = std::sqrt(sum_sq[j] / count);
  }
  auto rms = [&](auto member, std::array<double, kNumJoints>& out) {
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      double acc = 0.0;
      for (std::size_t i = start; i <= stop; ++i) {
        const double v = (log[i].*member)(ix(j));
        acc += v * v;
      }
      out[j] = std::sqrt(acc / count);
    }
  };
  rms(&LogRow::tau_pd_Nm, m.torque_rms_Nm.pd);
  rms(&LogRow::tau_gravity_Nm, m.torque_rms_Nm.gravity);
  rms(&LogRow::tau_inertial_Nm, m.torque_rms_Nm.inertial);
  rms(&LogRow::tau_coriolis_Nm, m.torque_rms_Nm.coriolis);
  rms(&LogRow::tau_friction_Nm, m.torque_rms_Nm.friction);
  rms(&LogRow::tau_command_Nm, m.torque_rms_Nm.command);

  // Response lag: the reference crosses lag_fraction of its displacement at start + window;
  // the measured angle crosses the same level later; the lag is the difference of the times.
  const std::size_t base_row = start - 1;  // last row at rest
  const double window_end_s = log[base_row].time_s + config.lag_window_s;
  std::size_t w = start;
  while (w + 1 < n && log[w].time_s < window_end_s - 0.5 * config.tick_s) {
    ++w;
  }
  double lag_sum = 0.0;
  int lag_count = 0;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const double ref0 = log[base_row].q_ref_rad(ix(j));
    const double meas0 = log[base_row].q_meas_rad(ix(j));
    const double disp = log[w].q_ref_rad(ix(j)) - ref0;
    if (std::abs(disp) < config.lag_min_displacement_rad) {
      continue;
    }
    const double sign = disp > 0 ? 1.0 : -1.0;
    const double level = config.lag_fraction * std::abs(disp);
    const double t_ref = first_crossing_s(log, base_row, ref0, sign, level,
                                          [j](const LogRow& r) { return r.q_ref_rad(ix(j)); });
    const double t_meas = first_crossing_s(log, base_row, meas0, sign, level,
                                           [j](const LogRow& r) { return r.q_meas_rad(ix(j)); });
    if (std::isfinite(t_ref) && std::isfinite(t_meas)) {
      m.response_lag_ms[j] = (t_meas - t_ref) * 1e3;
      lag_sum += m.response_lag_ms[j];
      ++lag_count;
    }
  }
  m.mean_response_lag_ms = lag_count > 0 ? lag_sum / lag_count : kNaN;

  // After the stop: rows (stop, stop + after_stop_s].
  const double after_end_s = m.stop_s + config.after_stop_s;
  std::size_t after_end = stop;
  while (after_end + 1 < n && log[after_end + 1].time_s <= after_end_s + 0.5 * config.tick_s) {
    ++after_end;
  }
  m.after_stop_covered_s = log[after_end].time_s - m.stop_s;
  const auto tool = tool_linear_accel_filtered_m_s2(log, config);
  if (after_end > stop) {
    std::array<double, 3> peak{};
    for (std::size_t i = stop + 1; i <= after_end; ++i) {
      for (std::size_t k = 0; k < 3; ++k) {
        if (std::abs(tool[i][k]) > peak[k]) {
          peak[k] = std::abs(tool[i][k]);
          m.tool_jitter_peak_after_stop_s[k] = log[i].time_s - m.stop_s;
        }
      }
      const JointVec<double> e = log[i].q_ref_rad - log[i].q_meas_rad;
      for (std::size_t j = 0; j < kNumJoints; ++j) {
        m.max_abs_error_after_stop_rad[j] =
            std::max(m.max_abs_error_after_stop_rad[j], std::abs(e(ix(j))));
      }
    }
    for (std::size_t k = 0; k < 3; ++k) {
      m.tool_jitter_after_stop_g[k] = peak[k] / kStandardGravity_m_s2;
    }
  }

  // Base high-frequency vibration from the start to the end of the after-stop window.
  const auto base = base_accel_highpassed_m_s2(log, config);
  double sum = 0.0;
  double sum_abs = 0.0;
  double peak = 0.0;
  for (std::size_t i = start; i <= after_end; ++i) {
    sum += base[i];
    sum_abs += std::abs(base[i]);
    peak = std::max(peak, std::abs(base[i]));
  }
  const double nb = static_cast<double>(after_end - start + 1);
  const double mean = sum / nb;
  double var = 0.0;
  for (std::size_t i = start; i <= after_end; ++i) {
    var += (base[i] - mean) * (base[i] - mean);
  }
  m.base_vibration = {peak, sum_abs / nb, var / nb};

  for (std::size_t j = 0; j < kNumJoints; ++j) {
    double acc = 0.0;
    for (std::size_t i = start; i <= after_end; ++i) {
      const double rate = (log[i].tau_command_Nm(ix(j)) - log[i - 1].tau_command_Nm(ix(j))) /
                          (log[i].time_s - log[i - 1].time_s);
      acc += rate * rate;
    }
    m.command_rate_rms_Nm_s[j] = std::sqrt(acc / nb);
  }

  // Saturation and faults over the whole log.
  std::uint16_t prev_fault = 0;
  for (const LogRow& r : log) {
    bool any = false;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      if (r.saturated[j]) {
        ++m.saturated_ticks_per_joint[j];
        any = true;
      }
    }
    m.saturated_ticks += any ? 1U : 0U;
    if (r.fault_code != 0 && r.fault_code != prev_fault) {
      ++m.faults;
    }
    prev_fault = r.fault_code;
  }
  return m;
}

namespace {

void num(std::string& s, double v) {
  if (!std::isfinite(v)) {
    s += "null";
    return;
  }
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  s += buf;
}

template <typename T, std::size_t N>
void arr(std::string& s, const std::array<T, N>& a) {
  s += '[';
  for (std::size_t i = 0; i < N; ++i) {
    if (i) {
      s += ", ";
    }
    num(s, static_cast<double>(a[i]));
  }
  s += ']';
}

void method_json(std::string& s, const MethodMetrics& m) {
  s += "{\n      \"max_abs_error_rad\": ";
  arr(s, m.max_abs_error_rad);
  s += ",\n      \"rms_error_rad\": ";
  arr(s, m.rms_error_rad);
  s += ",\n      \"response_lag_ms\": ";
  arr(s, m.response_lag_ms);
  s += ",\n      \"mean_response_lag_ms\": ";
  num(s, m.mean_response_lag_ms);
  s += ",\n      \"tool_jitter_after_stop_g\": {\"x\": ";
  num(s, m.tool_jitter_after_stop_g[0]);
  s += ", \"y\": ";
  num(s, m.tool_jitter_after_stop_g[1]);
  s += ", \"z\": ";
  num(s, m.tool_jitter_after_stop_g[2]);
  s += "},\n      \"tool_jitter_peak_after_stop_s\": {\"x\": ";
  num(s, m.tool_jitter_peak_after_stop_s[0]);
  s += ", \"y\": ";
  num(s, m.tool_jitter_peak_after_stop_s[1]);
  s += ", \"z\": ";
  num(s, m.tool_jitter_peak_after_stop_s[2]);
  s += "},\n      \"base_vibration\": {\"max\": ";
  num(s, m.base_vibration.max);
  s += ", \"mean\": ";
  num(s, m.base_vibration.mean);
  s += ", \"variance\": ";
  num(s, m.base_vibration.variance);
  s += "},\n      \"max_abs_error_after_stop_rad\": ";
  arr(s, m.max_abs_error_after_stop_rad);
  s += ",\n      \"saturated_ticks\": " + std::to_string(m.saturated_ticks);
  s += ",\n      \"saturated_ticks_per_joint\": ";
  arr(s, m.saturated_ticks_per_joint);
  s += ",\n      \"faults\": " + std::to_string(m.faults);
  s += ",\n      \"command_rate_rms_Nm_s\": ";
  arr(s, m.command_rate_rms_Nm_s);
  s += ",\n      \"torque_rms_Nm\": {\"pd\": ";
  arr(s, m.torque_rms_Nm.pd);
  s += ", \"gravity\": ";
  arr(s, m.torque_rms_Nm.gravity);
  s += ", \"inertial\": ";
  arr(s, m.torque_rms_Nm.inertial);
  s += ", \"coriolis\": ";
  arr(s, m.torque_rms_Nm.coriolis);
  s += ", \"friction\": ";
  arr(s, m.torque_rms_Nm.friction);
  s += ", \"command\": ";
  arr(s, m.torque_rms_Nm.command);
  s += "}";
  s += ",\n      \"start_s\": ";
  num(s, m.start_s);
  s += ",\n      \"stop_s\": ";
  num(s, m.stop_s);
  s += ",\n      \"after_stop_covered_s\": ";
  num(s, m.after_stop_covered_s);
  s += "\n    }";
}

struct FileCloser {
  void operator()(std::FILE* f) const { std::fclose(f); }
};

}  // namespace

std::string metrics_json(const std::vector<std::pair<std::string, MethodMetrics>>& methods,
                         const MetricsConfig& config) {
  std::string s = "{\n  \"methods\": {";
  for (std::size_t i = 0; i < methods.size(); ++i) {
    s += i ? ",\n    \"" : "\n    \"";
    s += methods[i].first + "\": ";
    method_json(s, methods[i].second);
  }
  s += "\n  },\n  \"definitions\": {\n    \"error\": \"q_ref - q_meas (motor encoder / gear "
       "ratio), rad, from start to stop\",\n    \"response_lag_ms\": \"time the measured angle "
       "first reaches ";
  num(s, config.lag_fraction * 100.0);
  s += " % of the reference displacement ";
  num(s, config.lag_window_s * 1e3);
  s += " ms after the start, minus the time the reference reaches it\",\n"
       "    \"tool_jitter_after_stop_g\": \"peak |tool linear acceleration| (specific force + "
       "gravity, tool frame, 2nd-order Butterworth low-pass ";
  num(s, config.tool_lowpass_Hz);
  s += " Hz) in the ";
  num(s, config.after_stop_s);
  s += " s after the stop\",\n    \"base_vibration\": \"base acceleration, 2nd-order "
       "Butterworth high-pass ";
  num(s, config.base_highpass_Hz);
  s += " Hz, from start to stop + after-stop window: max |a|, mean |a|, variance\"\n  }\n}\n";
  return s;
}

bool write_metrics_json(const std::string& path,
                        const std::vector<std::pair<std::string, MethodMetrics>>& methods,
                        const MetricsConfig& config) {
  std::unique_ptr<std::FILE, FileCloser> f(std::fopen(path.c_str(), "wb"));
  if (!f) {
    return false;
  }
  const std::string s = metrics_json(methods, config);
  return std::fputs(s.c_str(), f.get()) >= 0;
}

}  // namespace ffdrive::sim
