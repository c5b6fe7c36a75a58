// Dynamic parameter identification: excitation, data run, processing, WLS,
// consistency (see ident.hpp, docs/identification.md).
#include "ffdrive/sim/ident.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/QR>
#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "ffdrive/control/state_machine.hpp"
#include "ffdrive/sim/experiment.hpp"

namespace ffdrive::sim {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kN = static_cast<int>(kNumJoints);
constexpr Eigen::Index kNe = static_cast<Eigen::Index>(kNumJoints);

// Deterministic standard normal (explicit Box-Muller: the same numbers on every
// library).
class Normal {
 public:
  explicit Normal(std::uint64_t seed) : gen_(seed) {}
  double next() {
    if (have_) {
      have_ = false;
      return spare_;
    }
    double u1 = 0.0;
    do {
      u1 = static_cast<double>(gen_() >> 11) * 0x1.0p-53;
    } while (u1 <= 0.0);
    const double u2 = static_cast<double>(gen_() >> 11) * 0x1.0p-53;
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * kPi * u2);
    have_ = true;
    return r * std::cos(2.0 * kPi * u2);
  }

 private:
  std::mt19937_64 gen_;
  double spare_ = 0.0;
  bool have_ = false;
};

// Centre of each joint's excitation: the middle of Table 1 (J6's ±360° about
// 0).
JointVec<double> range_centre(const robot::Description& d) {
  return 0.5 * (d.q_min_rad + d.q_max_rad);
}

// Stacked, column-scaled [Y_B  I] over one period; returns cond (inf when rank
// deficient).
double condition_of(const Eigen::MatrixXd& a) {
  Eigen::MatrixXd s = a;
  for (Eigen::Index c = 0; c < s.cols(); ++c) {
    const double n = s.col(c).norm();
    if (n <= 0.0) {
      return std::numeric_limits<double>::infinity();
    }
    s.col(c) /= n;
  }
  const Eigen::MatrixXd g = s.transpose() * s;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(g, Eigen::EigenvaluesOnly);
  const double lo = es.eigenvalues().minCoeff();
  const double hi = es.eigenvalues().maxCoeff();
  if (!(lo > 0.0)) {
    return std::numeric_limits<double>::infinity();
  }
  return std::sqrt(hi / lo);
}

// One block of observation rows from a standard regressor: base columns and the offsets.
void observation_rows(const BaseParams& bp, const robot::Regressor<double>& y,
                      Eigen::Ref<Eigen::MatrixXd> rows) {
  for (int k = 0; k < bp.num_base; ++k) {
    rows.col(k) = y.col(bp.base_columns[static_cast<std::size_t>(k)]);
  }
  rows.rightCols(kNe).setIdentity();
}

// Enforces the rest-to-rest constraints on raw coefficients, then scales each
// joint into its limits and the whole set into the torque margin.
Excitation shape_excitation(const robot::Description& desc, const ExcitationOptions& opt,
                            const Eigen::MatrixXd& a_raw, const Eigen::MatrixXd& b_raw) {
  Excitation e;
  e.base_frequency_Hz = opt.base_frequency_Hz;
  e.harmonics = opt.harmonics;
  e.periods = opt.periods;
  e.a = a_raw;
  e.b = b_raw;
  const Eigen::Index h = opt.harmonics;
  Eigen::VectorXd k(h);
  for (Eigen::Index i = 0; i < h; ++i) {
    k(i) = static_cast<double>(i + 1);
  }
  for (Eigen::Index j = 0; j < kNe; ++j) {
    // sum_k a_jk = 0 (q̇(0) = 0) and sum_k k b_jk = 0 (q̈(0) = 0): orthogonal
    // projections.
    e.a.row(j).array() -= e.a.row(j).mean();
    const double kb = e.b.row(j).dot(k.transpose());
    e.b.row(j) -= (kb / k.squaredNorm()) * k.transpose();
  }
  e.q0_rad.setZero();
  const JointVec<double> centre = range_centre(desc);
  const JointVec<double> half = 0.5 * (desc.q_max_rad - desc.q_min_rad);
  const JointVec<double> qd_lim = opt.velocity_fraction * desc.qd_max_rad_s;
  const JointVec<double> qdd_lim = opt.acceleration_fraction * desc.qdd_max_rad_s2;
  // Per joint: scale the shape to the tightest of range, speed and
  // acceleration, centred.
  ExcitationPeaks p = excitation_peaks(e, desc);
  for (Eigen::Index j = 0; j < kNe; ++j) {
    const double span = 0.5 * (p.q_max_rad(j) - p.q_min_rad(j));
    double s = std::numeric_limits<double>::infinity();
    if (span > 0.0)
      s = std::min(s, opt.range_fraction * half(j) / span);
    if (p.qd_abs_max_rad_s(j) > 0.0)
      s = std::min(s, qd_lim(j) / p.qd_abs_max_rad_s(j));
    if (p.qdd_abs_max_rad_s2(j) > 0.0)
      s = std::min(s, qdd_lim(j) / p.qdd_abs_max_rad_s2(j));
    if (!std::isfinite(s))
      s = 0.0;
    e.a.row(j) *= s;
    e.b.row(j) *= s;
    const double mid = 0.5 * (p.q_max_rad(j) + p.q_min_rad(j)) * s;
    e.q0_rad(j) = centre(j) - mid;
  }
  // Torque margin on the nominal model: shrink every joint's motion about its
  // centre.
  for (int iter = 0; iter < 30; ++iter) {
    p = excitation_peaks(e, desc);
    double worst = 0.0;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const double peak = desc.drives[j].peak_joint_torque_Nm();
      worst = std::max(worst, p.tau_abs_max_Nm(static_cast<Eigen::Index>(j)) / peak);
    }
    if (worst <= opt.torque_fraction)
      break;
    const double g = 0.9;
    for (Eigen::Index j = 0; j < kNe; ++j) {
      const double mid = 0.5 * (p.q_max_rad(j) + p.q_min_rad(j));
      e.a.row(j) *= g;
      e.b.row(j) *= g;
      // keep the trajectory's midpoint where it was: q0 moves with the scaled
      // oscillation
      const double mid_osc = mid - e.q0_rad(j);
      e.q0_rad(j) = mid - g * mid_osc;
    }
  }
  return e;
}

}  // namespace

// --- excitation
// -------------------------------------------------------------------------------

void Excitation::eval(double t_s, JointVec<double>& q, JointVec<double>& qd,
                      JointVec<double>& qdd) const {
  const double w = 2.0 * kPi * base_frequency_Hz;
  q = q0_rad;
  qd.setZero();
  qdd.setZero();
  for (Eigen::Index k = 0; k < a.cols(); ++k) {
    const double wk = w * static_cast<double>(k + 1);
    const double sn = std::sin(wk * t_s);
    const double cs = std::cos(wk * t_s);
    for (Eigen::Index j = 0; j < kNe; ++j) {
      q(j) += a(j, k) / wk * sn - b(j, k) / wk * cs;
      qd(j) += a(j, k) * cs + b(j, k) * sn;
      qdd(j) += -a(j, k) * wk * sn + b(j, k) * wk * cs;
    }
  }
}

std::vector<JointVec<double>> Excitation::joint_points() const {
  const auto n = static_cast<std::size_t>(std::llround(duration_s() / kTick_s));
  std::vector<JointVec<double>> out;
  out.reserve(n + 1);
  JointVec<double> q, qd, qdd;
  for (std::size_t i = 0; i <= n; ++i) {
    eval(static_cast<double>(i) * kTick_s, q, qd, qdd);
    out.push_back(q);
  }
  return out;
}

ExcitationPeaks excitation_peaks(const Excitation& e, const robot::Description& desc) {
  ExcitationPeaks p;
  const double inf = std::numeric_limits<double>::infinity();
  p.q_min_rad.setConstant(inf);
  p.q_max_rad.setConstant(-inf);
  p.qd_abs_max_rad_s.setZero();
  p.qdd_abs_max_rad_s2.setZero();
  p.tau_abs_max_Nm.setZero();
  const robot::RneaModel<double> model = robot::make_rnea_model<double>(desc);
  robot::RneaData<double> data;
  const int n = static_cast<int>(std::llround(e.period_s() / kTick_s));
  JointVec<double> q, qd, qdd;
  for (int i = 0; i < n; ++i) {
    e.eval(static_cast<double>(i) * kTick_s, q, qd, qdd);
    p.q_min_rad = p.q_min_rad.cwiseMin(q);
    p.q_max_rad = p.q_max_rad.cwiseMax(q);
    p.qd_abs_max_rad_s = p.qd_abs_max_rad_s.cwiseMax(qd.cwiseAbs());
    p.qdd_abs_max_rad_s2 = p.qdd_abs_max_rad_s2.cwiseMax(qdd.cwiseAbs());
    if (i % 10 == 0) {  // torque on a 10 ms grid: smooth at <= 1 Hz harmonics
      const JointVec<double>& tau = robot::inverse_dynamics(model, data, q, qd, qdd);
      p.tau_abs_max_Nm = p.tau_abs_max_Nm.cwiseMax(tau.cwiseAbs());
    }
  }
  return p;
}

double excitation_condition(const Excitation& e, const robot::Description& desc,
                            const BaseParams& bp, int samples) {
  const robot::RneaModel<double> model = robot::make_rnea_model<double>(desc);
  robot::RneaData<double> data;
  const Eigen::Index cols = bp.num_base + kNe;
  Eigen::MatrixXd a(kNe * samples, cols);
  JointVec<double> q, qd, qdd;
  for (int i = 0; i < samples; ++i) {
    e.eval(e.period_s() * static_cast<double>(i) / static_cast<double>(samples), q, qd, qdd);
    robot::Regressor<double> y;
    robot::regressor(model, data, q, qd, qdd, y);
    observation_rows(bp, y, a.middleRows(kNe * i, kNe));
  }
  return condition_of(a);
}

Excitation optimise_excitation(const robot::Description& desc, const BaseParams& bp,
                               const ExcitationOptions& opt) {
  Normal rng(opt.seed);
  const Eigen::Index h = opt.harmonics;
  Eigen::MatrixXd a(kNe, h), b(kNe, h);
  for (Eigen::Index j = 0; j < kNe; ++j) {
    for (Eigen::Index k = 0; k < h; ++k) {
      a(j, k) = rng.next();
      b(j, k) = rng.next();
    }
  }
  auto cost = [&](const Eigen::MatrixXd& ar, const Eigen::MatrixXd& br, Excitation& out) {
    out = shape_excitation(desc, opt, ar, br);
    out.condition_number = excitation_condition(out, desc, bp, opt.samples_per_period);
    return out.condition_number;
  };
  Excitation best;
  double best_cost = cost(a, b, best);
  const double initial = best_cost;
  // (1+1) evolution strategy with the 1/5 success rule: robust on this
  // non-smooth cost.
  double sigma = 0.3;
  for (int it = 0; it < opt.iterations; ++it) {
    Eigen::MatrixXd a2 = a, b2 = b;
    for (Eigen::Index j = 0; j < kNe; ++j) {
      for (Eigen::Index k = 0; k < h; ++k) {
        a2(j, k) += sigma * rng.next();
        b2(j, k) += sigma * rng.next();
      }
    }
    Excitation cand;
    const double c = cost(a2, b2, cand);
    if (c < best_cost) {
      best_cost = c;
      best = cand;
      a = a2;
      b = b2;
      sigma *= 1.5;
    } else {
      sigma *= std::pow(1.5, -0.25);
    }
    sigma = std::clamp(sigma, 1e-3, 2.0);
  }
  best.initial_condition_number = initial;
  return best;
}

// --- data run
// ---------------------------------------------------------------------------------

IdentData ident_data_from_log(const Log& log, const robot::Description& desc,
                              const RunOptions& opt) {
  IdentData d;
  d.payload_known = true;  // the run's payload, as the controller was told it
  d.payload = payload_from_mass(opt.payload_kg, desc);
  Normal rng(opt.noise_seed ^ opt.seed);
  // Holding, tracking and stopping rows: the rest before and after the motion is valid data
  // (gravity only) and gives the zero-phase filter its lead-in and run-out.
  const auto holding = static_cast<std::uint8_t>(control::State::kHolding);
  const auto tracking = static_cast<std::uint8_t>(control::State::kTracking);
  const auto stopping = static_cast<std::uint8_t>(control::State::kStopping);
  for (const LogRow& r : log) {
    if (r.state != holding && r.state != tracking && r.state != stopping) {
      continue;
    }
    JointVec<double> tau;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const Eigen::Index e = static_cast<Eigen::Index>(j);
      const robot::Drive& dr = desc.drives[j];
      const double noise = opt.torque_noise_fraction * dr.motor_rated_torque_Nm * rng.next();
      tau(e) = (r.motor_torque_actual_Nm(e) + noise) * dr.gear_ratio;
    }
    d.time_s.push_back(r.time_s);
    d.q_rad.push_back(r.q_meas_rad);
    d.tau_Nm.push_back(tau);
  }
  return d;
}

IdentData run_points(const std::vector<JointVec<double>>& points, const RunOptions& opt,
                     std::string* message) {
  ExperimentConfig cfg;
  cfg.method = opt.method;
  // A double controller: the decoded angle is then the encoder count exactly
  // scaled (a drive logs counts), not a float32 rounding of it.
  cfg.scalar = Scalar::kDouble;
  cfg.plant.seed = opt.seed;
  cfg.plant.payload_kg = opt.payload_kg;
  cfg.controller_payload = payload_from_mass(opt.payload_kg, cfg.controller_description);
  cfg.settle_s = 0.5;  // > ProcessOptions::trim_s: the trimmed filter edges fall on rest
  cfg.after_stop_s = 0.5;
  cfg.progress = opt.progress;
  const ExperimentResult r = run_experiment(points, cfg);
  if (!r.completed) {
    if (message != nullptr)
      *message = r.message.empty() ? "the run did not complete" : r.message;
    return {};
  }
  return ident_data_from_log(r.log, cfg.controller_description, opt);
}

IdentData run_excitation(const Excitation& e, const RunOptions& opt, std::string* message) {
  return run_points(e.joint_points(), opt, message);
}

// --- processing
// -------------------------------------------------------------------------------

std::vector<double> filtfilt(const std::vector<double>& x, double cutoff_Hz, double sample_Hz) {
  std::vector<double> y(x.size());
  Biquad fwd = Biquad::lowpass(cutoff_Hz, sample_Hz);
  for (std::size_t i = 0; i < x.size(); ++i) {
    y[i] = fwd.step(x[i]);
  }
  Biquad bwd = Biquad::lowpass(cutoff_Hz, sample_Hz);
  for (std::size_t i = x.size(); i-- > 0;) {
    y[i] = bwd.step(y[i]);
  }
  return y;
}

namespace {

std::vector<double> central_first(const std::vector<double>& f, double dt) {
  std::vector<double> d(f.size(), 0.0);
  for (std::size_t i = 1; i + 1 < f.size(); ++i)
    d[i] = (f[i + 1] - f[i - 1]) / (2.0 * dt);
  return d;
}

std::vector<double> central_second(const std::vector<double>& f, double dt) {
  std::vector<double> d(f.size(), 0.0);
  for (std::size_t i = 1; i + 1 < f.size(); ++i)
    d[i] = (f[i + 1] - 2.0 * f[i] + f[i - 1]) / (dt * dt);
  return d;
}

}  // namespace

Samples process(const IdentData& data, const ProcessOptions& opt, const robot::Description& desc) {
  Samples s;
  s.payload_known = data.payload_known;
  s.payload = data.payload;
  const std::size_t n = data.time_s.size();
  if (n < 8) {
    return s;
  }
  const double dt = (data.time_s.back() - data.time_s.front()) / static_cast<double>(n - 1);
  const double fs = 1.0 / dt;
  const robot::RneaModel<double> nominal = robot::make_rnea_model<double>(desc);
  struct Joint {
    std::vector<double> th, thd, thdd, q, qd, qdd, tau;
  };
  std::array<Joint, kNumJoints> jt;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const Eigen::Index e = static_cast<Eigen::Index>(j);
    std::vector<double> qj(n), tj(n);
    for (std::size_t i = 0; i < n; ++i) {
      qj[i] = data.q_rad[i](e);
      tj[i] = data.tau_Nm[i](e);
    }
    Joint& J = jt[j];
    J.th = filtfilt(qj, opt.cutoff_Hz, fs);
    J.tau = filtfilt(tj, opt.cutoff_Hz, fs);  // the same filter on torque: no relative delay
    J.thd = central_first(J.th, dt);          // central differences on the filtered angle
    J.thdd = central_second(J.th, dt);
    if (!opt.deflection_compensation) {
      J.q = J.th;
      J.qd = J.thd;
      J.qdd = J.thdd;
      continue;
    }
    // Gear deflection from the RAW samples (the friction step at a velocity reversal is sharp
    // in the raw torque; evaluated on filtered velocities it would not match the filtered
    // torque): d delta' + k delta = tau_gear, solved exactly per step with tau_gear held (its
    // time constant d/k is about 1 ms, comparable to the step). Then the same filter.
    const robot::Drive& dr = desc.drives[j];
    const double k = dr.gear_stiffness_Nm_per_rad;
    const double decay =
        dr.gear_damping_Nms_per_rad > 0.0 ? std::exp(-dt * k / dr.gear_damping_Nms_per_rad) : 0.0;
    const std::vector<double> thd_raw = central_first(qj, dt);
    const std::vector<double> thdd_raw = central_second(qj, dt);
    std::vector<double> q_raw(n);
    double delta = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      const double tau_gear = tj[i] - nominal.armature_kgm2(e) * thdd_raw[i] -
                              robot::friction_torque(nominal, e, thd_raw[i]);
      const double target = tau_gear / k;
      delta = i == 0 ? target : target + (delta - target) * decay;
      q_raw[i] = qj[i] - delta;
    }
    J.q = filtfilt(q_raw, opt.cutoff_Hz, fs);
    J.qd = central_first(J.q, dt);
    J.qdd = central_second(J.q, dt);
  }
  const auto trim = static_cast<std::size_t>(std::max(2.0, std::round(opt.trim_s * fs)));
  const auto dec = static_cast<std::size_t>(std::max(1, opt.decimation));
  s.sample_period_s = dt * static_cast<double>(dec);
  for (std::size_t i = trim; i + trim < n; i += dec) {
    JointVec<double> q, qd, qdd, th, thd, thdd, tau;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const Eigen::Index e = static_cast<Eigen::Index>(j);
      q(e) = jt[j].q[i];
      qd(e) = jt[j].qd[i];
      qdd(e) = jt[j].qdd[i];
      th(e) = jt[j].th[i];
      thd(e) = jt[j].thd[i];
      thdd(e) = jt[j].thdd[i];
      tau(e) = jt[j].tau[i];
    }
    s.time_s.push_back(data.time_s[i]);
    s.q.push_back(q);
    s.qd.push_back(qd);
    s.qdd.push_back(qdd);
    s.q_motor.push_back(th);
    s.qd_motor.push_back(thd);
    s.qdd_motor.push_back(thdd);
    s.tau.push_back(tau);
  }
  return s;
}

void sample_regressor(const robot::RneaModel<double>& model, robot::RneaData<double>& data,
                      const Samples& s, std::size_t i, robot::Regressor<double>& y) {
  robot::regressor(model, data, s.q[i], s.qd[i], s.qdd[i], y);
  // Armature and friction act on the rotor: their columns at the rotor state.
  for (Eigen::Index j = 0; j < kNe; ++j) {
    const Eigen::Index b = j * robot::kParamsPerJoint;
    double c = 0.0, v = 0.0, st = 0.0;
    robot::rnea_detail::friction_basis(model, j, s.qd_motor[i](j), c, v, st);
    y(j, b + robot::kIA) = s.qdd_motor[i](j);
    y(j, b + robot::kFC) = c;
    y(j, b + robot::kFV) = v;
    y(j, b + robot::kFS) = st;
  }
}

// --- consistency
// ------------------------------------------------------------------------------

Consistency check_consistency(const robot::StdParams& pi) {
  Consistency c;
  c.all_ok = true;
  std::string bad;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const Eigen::Index b = static_cast<Eigen::Index>(j) * robot::kParamsPerJoint;
    Mat3<double> inertia;
    inertia << pi(b + robot::kXX), pi(b + robot::kXY), pi(b + robot::kXZ), pi(b + robot::kXY),
        pi(b + robot::kYY), pi(b + robot::kYZ), pi(b + robot::kXZ), pi(b + robot::kYZ),
        pi(b + robot::kZZ);
    const Vec3<double> h(pi(b + robot::kMX), pi(b + robot::kMY), pi(b + robot::kMZ));
    const double m = pi(b + robot::kM);
    Eigen::Matrix4d pseudo = Eigen::Matrix4d::Zero();
    pseudo.topLeftCorner<3, 3>() = 0.5 * inertia.trace() * Mat3<double>::Identity() - inertia;
    pseudo.topRightCorner<3, 1>() = h;
    pseudo.bottomLeftCorner<1, 3>() = h.transpose();
    pseudo(3, 3) = m;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> es(pseudo, Eigen::EigenvaluesOnly);
    LinkConsistency& l = c.links[j];
    l.mass_kg = m;
    l.min_pseudo_inertia_eig = es.eigenvalues().minCoeff();
    l.ok = m > 0.0 && l.min_pseudo_inertia_eig > 0.0;
    const bool drive =
        pi(b + robot::kIA) > 0.0 && pi(b + robot::kFC) >= 0.0 && pi(b + robot::kFV) >= 0.0;
    c.drive_ok[j] = drive;
    if (!l.ok) {
      bad += " link" + std::to_string(j + 1);
    }
    if (!drive) {
      bad += " drive" + std::to_string(j + 1);
    }
    c.all_ok = c.all_ok && l.ok && drive;
  }
  c.summary = c.all_ok ? "physically consistent: every link has m > 0 and a "
                         "positive-definite "
                         "pseudo-inertia, every drive IA > 0, FC >= 0, FV >= 0"
                       : "NOT physically consistent:" + bad;
  return c;
}

robot::StdParams consistent_completion(const BaseParams& bp, const Eigen::VectorXd& beta,
                                       const robot::StdParams& prior) {
  // Relative weights: a parameter's deviation from the CAD value counts in
  // units of that value (with a floor per kind, so zero CAD entries are not
  // pinned infinitely hard).
  auto weight = [&](int index) {
    const int k = index % robot::kParamsPerJoint;
    double floor = 1e-4;  // inertia [kg m²], armature
    if (k >= robot::kMX && k <= robot::kMZ)
      floor = 1e-3;  // kg m
    else if (k == robot::kM)
      floor = 0.1;  // kg
    else if (k >= robot::kFC)
      floor = 0.05;  // N m, N m s/rad
    return 1.0 / std::max(std::abs(prior(index)), floor);
  };
  const auto nb = static_cast<Eigen::Index>(bp.num_base);
  const auto nd = static_cast<Eigen::Index>(bp.dependent_columns.size());
  Eigen::MatrixXd a(nb + nd, nd);
  Eigen::VectorXd r(nb + nd);
  for (Eigen::Index i = 0; i < nb; ++i) {
    const int col = bp.base_columns[static_cast<std::size_t>(i)];
    const double w = weight(col);
    a.row(i) = w * bp.combination.row(i);
    r(i) = w * (beta(i) - prior(col));
  }
  for (Eigen::Index i = 0; i < nd; ++i) {
    const int col = bp.dependent_columns[static_cast<std::size_t>(i)];
    const double w = weight(col);
    a.row(nb + i).setZero();
    a(nb + i, i) = w;
    r(nb + i) = w * prior(col);
  }
  const Eigen::VectorXd x = a.colPivHouseholderQr().solve(r);  // pi_D
  robot::StdParams pi = robot::StdParams::Zero();
  const Eigen::VectorXd pb = beta - bp.combination * x;  // pi_B = beta - K pi_D
  for (Eigen::Index i = 0; i < nb; ++i) {
    pi(bp.base_columns[static_cast<std::size_t>(i)]) = pb(i);
  }
  for (Eigen::Index i = 0; i < nd; ++i) {
    pi(bp.dependent_columns[static_cast<std::size_t>(i)]) = x(i);
  }
  return pi;
}

namespace {

constexpr int kVarsPerJoint = 14;  // 10 entries of L, then IA, FC, FV (as roots) and FS

// x -> pi: per link J = L Lᵀ = [[Σ, h], [hᵀ, m]], I = tr(Σ) 1 − Σ (about the link origin).
robot::StdParams params_from_vars(const Eigen::VectorXd& x) {
  robot::StdParams pi;
  for (Eigen::Index j = 0; j < kNe; ++j) {
    const Eigen::Index v = j * kVarsPerJoint;
    const Eigen::Index b = j * robot::kParamsPerJoint;
    Eigen::Matrix4d l = Eigen::Matrix4d::Zero();
    Eigen::Index k = 0;
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c <= r; ++c) {
        l(r, c) = x(v + k++);
      }
    }
    const Eigen::Matrix4d jm = l * l.transpose();
    const Mat3<double> sigma = jm.topLeftCorner<3, 3>();
    const Mat3<double> inertia = sigma.trace() * Mat3<double>::Identity() - sigma;
    pi(b + robot::kXX) = inertia(0, 0);
    pi(b + robot::kXY) = inertia(0, 1);
    pi(b + robot::kXZ) = inertia(0, 2);
    pi(b + robot::kYY) = inertia(1, 1);
    pi(b + robot::kYZ) = inertia(1, 2);
    pi(b + robot::kZZ) = inertia(2, 2);
    pi(b + robot::kMX) = jm(0, 3);
    pi(b + robot::kMY) = jm(1, 3);
    pi(b + robot::kMZ) = jm(2, 3);
    pi(b + robot::kM) = jm(3, 3);
    pi(b + robot::kIA) = x(v + 10) * x(v + 10);
    pi(b + robot::kFC) = x(v + 11) * x(v + 11);
    pi(b + robot::kFV) = x(v + 12) * x(v + 12);
    pi(b + robot::kFS) = x(v + 13);
  }
  return pi;
}

// pi -> x for a physical pi (the CAD start): Cholesky of each pseudo-inertia.
Eigen::VectorXd vars_from_params(const robot::StdParams& pi) {
  Eigen::VectorXd x(kNe * kVarsPerJoint);
  for (Eigen::Index j = 0; j < kNe; ++j) {
    const Eigen::Index v = j * kVarsPerJoint;
    const Eigen::Index b = j * robot::kParamsPerJoint;
    Mat3<double> inertia;
    inertia << pi(b + robot::kXX), pi(b + robot::kXY), pi(b + robot::kXZ), pi(b + robot::kXY),
        pi(b + robot::kYY), pi(b + robot::kYZ), pi(b + robot::kXZ), pi(b + robot::kYZ),
        pi(b + robot::kZZ);
    Eigen::Matrix4d jm = Eigen::Matrix4d::Zero();
    jm.topLeftCorner<3, 3>() = 0.5 * inertia.trace() * Mat3<double>::Identity() - inertia;
    jm(0, 3) = jm(3, 0) = pi(b + robot::kMX);
    jm(1, 3) = jm(3, 1) = pi(b + robot::kMY);
    jm(2, 3) = jm(3, 2) = pi(b + robot::kMZ);
    jm(3, 3) = pi(b + robot::kM);
    const Eigen::Matrix4d l = jm.llt().matrixL();
    Eigen::Index k = 0;
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c <= r; ++c) {
        x(v + k++) = l(r, c);
      }
    }
    x(v + 10) = std::sqrt(std::max(pi(b + robot::kIA), 0.0));
    x(v + 11) = std::sqrt(std::max(pi(b + robot::kFC), 0.0));
    x(v + 12) = std::sqrt(std::max(pi(b + robot::kFV), 0.0));
    x(v + 13) = pi(b + robot::kFS);
  }
  return x;
}

}  // namespace

ConsistentFit consistent_fit(const BaseParams& bp, const Eigen::VectorXd& beta_hat,
                             const Eigen::MatrixXd& information, const robot::StdParams& prior,
                             double prior_weight) {
  ConsistentFit fit;
  const Eigen::Index nb = bp.num_base;
  // Residual r = [U (beta(pi) - beta_hat); sqrt(w) W (pi - pi_CAD)], U^T U = F.
  const Eigen::MatrixXd u = information.llt().matrixU();
  Eigen::VectorXd wprior(robot::kNumStdParams);
  for (int i = 0; i < robot::kNumStdParams; ++i) {
    const int k = i % robot::kParamsPerJoint;
    double floor = 1e-4;
    if (k >= robot::kMX && k <= robot::kMZ)
      floor = 1e-3;
    else if (k == robot::kM)
      floor = 0.1;
    else if (k >= robot::kFC)
      floor = 0.05;
    wprior(i) = std::sqrt(prior_weight) / std::max(std::abs(prior(i)), floor);
  }
  Eigen::VectorXd x = vars_from_params(prior);
  // log det of each link's L relative to the CAD one: a barrier that keeps every pseudo-inertia
  // strictly positive definite (the unconstrained optimum may sit on the singular boundary,
  // e.g. a massless-looking link), zero at the CAD values.
  auto log_det_l = [](const Eigen::VectorXd& xv, Eigen::Index j) {
    const Eigen::Index v = j * kVarsPerJoint;
    // diagonal of L: entries 0, 2, 5, 9 of the row-wise lower triangle
    return std::log(std::abs(xv(v + 0) * xv(v + 2) * xv(v + 5) * xv(v + 9)));
  };
  std::array<double, kNumJoints> log_det0{};
  for (Eigen::Index j = 0; j < kNe; ++j)
    log_det0[static_cast<std::size_t>(j)] = log_det_l(x, j);
  auto residual = [&](const Eigen::VectorXd& xv) {
    const robot::StdParams pi = params_from_vars(xv);
    Eigen::VectorXd r(nb + robot::kNumStdParams + kNe);
    r.head(nb) = u * (to_base(bp, pi) - beta_hat);
    r.segment(nb, robot::kNumStdParams) = wprior.cwiseProduct(pi - prior);
    for (Eigen::Index j = 0; j < kNe; ++j)
      r(nb + robot::kNumStdParams + j) =
          std::sqrt(prior_weight) * (log_det_l(xv, j) - log_det0[static_cast<std::size_t>(j)]);
    return r;
  };
  Eigen::VectorXd r = residual(x);
  double cost = r.squaredNorm();
  double mu = 1e-3;
  const Eigen::Index nx = x.size();
  bool done = false;
  for (int it = 0; it < 100 && !done; ++it) {
    fit.iterations = it + 1;
    Eigen::MatrixXd jac(r.size(), nx);
    for (Eigen::Index c = 0; c < nx; ++c) {
      const double h = 1e-7 * std::max(1.0, std::abs(x(c)));
      Eigen::VectorXd xp = x, xm = x;
      xp(c) += h;
      xm(c) -= h;
      jac.col(c) = (residual(xp) - residual(xm)) / (2.0 * h);
    }
    const Eigen::MatrixXd jtj = jac.transpose() * jac;
    const Eigen::VectorXd g = jac.transpose() * r;
    bool improved = false;
    for (int tries = 0; tries < 20 && !improved; ++tries) {
      Eigen::MatrixXd lhs = jtj;
      lhs.diagonal().array() += mu * (jtj.diagonal().array() + 1e-12);
      const Eigen::VectorXd step = lhs.ldlt().solve(-g);
      const Eigen::VectorXd xn = x + step;
      const Eigen::VectorXd rn = residual(xn);
      const double cn = rn.squaredNorm();
      if (std::isfinite(cn) && cn < cost) {
        done = (cost - cn) < 1e-7 * cost;  // converged: the χ² moves by < 1e-7 relative
        x = xn;
        r = rn;
        cost = cn;
        mu = std::max(mu / 3.0, 1e-9);
        improved = true;
      } else {
        mu *= 4.0;
      }
    }
    if (!improved)
      break;
  }
  fit.pi = params_from_vars(x);
  fit.beta = to_base(bp, fit.pi);
  const Eigen::VectorXd d = fit.beta - beta_hat;
  fit.chi2_increase = d.dot(information * d);
  return fit;
}

// --- least squares
// ----------------------------------------------------------------------------

Identified identify(const BaseParams& bp, const robot::Description& desc, const Samples& s,
                    const IdentifyOptions& opt) {
  Identified out;
  const robot::RneaModel<double> model = robot::make_rnea_model<double>(desc);
  robot::RneaData<double> data;
  const auto n = static_cast<Eigen::Index>(s.q.size());
  const Eigen::Index p = bp.num_base + kNe;
  if (n * kNe <= p) {
    return out;
  }
  Eigen::MatrixXd a(kNe * n, p);
  Eigen::VectorXd y(kNe * n);
  for (Eigen::Index i = 0; i < n; ++i) {
    const auto u = static_cast<std::size_t>(i);
    robot::Regressor<double> yi;
    sample_regressor(model, data, s, u, yi);
    observation_rows(bp, yi, a.middleRows(kNe * i, kNe));
    y.segment(kNe * i, kNe) = s.tau[u];
  }
  // Column scaling for the numerics; the estimate is unscaled afterwards.
  Eigen::VectorXd scale(p);
  for (Eigen::Index c = 0; c < p; ++c) {
    const double v = a.col(c).norm();
    scale(c) = v > 0.0 ? v : 1.0;
  }
  auto solve = [&](const JointVec<double>& w, Eigen::VectorXd& theta, Eigen::MatrixXd& aw,
                   Eigen::VectorXd& yw) {
    aw = a;
    yw = y;
    for (Eigen::Index i = 0; i < n; ++i) {
      for (Eigen::Index j = 0; j < kNe; ++j) {
        aw.row(kNe * i + j) *= w(j);
        yw(kNe * i + j) *= w(j);
      }
    }
    for (Eigen::Index c = 0; c < p; ++c) {
      aw.col(c) /= scale(c);
    }
    // Normal equations on the column-scaled matrix: its condition number is ~35 (squared ~10³),
    // so this loses nothing against a QR and is far cheaper on 10⁴ rows.
    const Eigen::MatrixXd g = aw.transpose() * aw;
    const Eigen::VectorXd z = g.ldlt().solve(aw.transpose() * yw);
    theta = z.cwiseQuotient(scale);
    return z;
  };
  auto residual_rms = [&](const Eigen::VectorXd& theta) {
    const Eigen::VectorXd rho = y - a * theta;
    JointVec<double> rms = JointVec<double>::Zero();
    for (Eigen::Index i = 0; i < n; ++i) {
      rms += rho.segment(kNe * i, kNe).cwiseAbs2();
    }
    return JointVec<double>((rms / static_cast<double>(n)).cwiseSqrt());
  };
  Eigen::VectorXd theta, yw;
  Eigen::MatrixXd aw;
  solve(JointVec<double>::Ones(), theta, aw, yw);
  out.beta_ols = theta.head(bp.num_base);
  if (opt.weighted) {
    // Gautier's WLS: each joint's equations weighted by 1/σ_j of its OLS
    // residual.
    const JointVec<double> sigma = residual_rms(theta);
    for (Eigen::Index j = 0; j < kNe; ++j) {
      out.weight(j) = sigma(j) > 0.0 ? 1.0 / sigma(j) : 1.0;
    }
    solve(out.weight, theta, aw, yw);
  }
  out.rows = static_cast<int>(kNe * n);
  out.beta = theta.head(bp.num_base);
  out.offset_Nm = theta.tail(kNe);
  out.residual_rms_Nm = residual_rms(theta);
  // Covariance of the scaled estimate: s² (Awᵀ Aw)⁻¹, s² the weighted residual
  // variance.
  const Eigen::MatrixXd gram = aw.transpose() * aw;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(gram);
  const Eigen::VectorXd lambda = es.eigenvalues();  // singular values of Aw, squared, ascending
  out.condition_number = lambda(0) > 0.0 ? std::sqrt(lambda(lambda.size() - 1) / lambda(0))
                                         : std::numeric_limits<double>::infinity();
  const Eigen::VectorXd z = theta.cwiseProduct(scale);
  const double s2 = (yw - aw * z).squaredNorm() / static_cast<double>(aw.rows() - p);
  const Eigen::MatrixXd v = es.eigenvectors();
  Eigen::VectorXd var = Eigen::VectorXd::Zero(p);
  for (Eigen::Index k = 0; k < lambda.size(); ++k) {
    if (lambda(k) > 0.0) {
      var += v.col(k).cwiseAbs2() / lambda(k);
    }
  }
  const Eigen::VectorXd stdev = (s2 * var).cwiseSqrt().cwiseQuotient(scale);
  out.beta_std = stdev.head(bp.num_base);
  out.offset_std_Nm = stdev.tail(kNe);
  // Information of the unscaled estimate: diag(scale) Awᵀ Aw diag(scale) / s², then the offsets
  // eliminated (Schur complement), which is the information about beta alone.
  const Eigen::MatrixXd full =
      scale.asDiagonal() * gram * scale.asDiagonal() / std::max(s2, 1e-300);
  const Eigen::Index nb = bp.num_base;
  const Eigen::MatrixXd foo = full.bottomRightCorner(kNe, kNe);
  out.information = full.topLeftCorner(nb, nb) -
                    full.topRightCorner(nb, kNe) * foo.ldlt().solve(full.bottomLeftCorner(kNe, nb));
  // The known payload out: its base parameters (the model is linear in link 6's parameters, so
  // this is the same as subtracting Y·π_payload from every measured torque), then the arm's
  // standard vector, completed towards the CAD arm. Unknown: the whole model, the CAD prior
  // with the description's payload lumped in.
  out.payload_known = s.payload_known;
  out.payload = s.payload_known ? s.payload : robot::no_payload();
  out.beta_payload = to_base(bp, robot::with_payload(robot::StdParams::Zero(), out.payload));
  const Eigen::VectorXd beta_arm = out.beta_arm();
  const robot::StdParams prior =
      s.payload_known ? robot::arm_parameters(desc) : robot::standard_parameters(desc);
  out.pi.payload = out.payload;
  out.pi.payload_lumped = !s.payload_known;
  out.pi.arm = consistent_completion(bp, beta_arm, prior);
  out.unconstrained = check_consistency(out.pi.arm);
  out.consistent = consistent_fit(bp, beta_arm, out.information, prior);
  if (opt.enforce_consistency && !out.unconstrained.all_ok) {
    out.pi.arm = out.consistent.pi;
    out.consistent_used = true;
  }
  out.consistency = check_consistency(out.pi.arm);
  return out;
}

// --- torque prediction
// ------------------------------------------------------------------------

TorqueCheck predict_torque(const robot::Description& desc, const robot::StdParams& pi,
                           const Samples& s, const JointVec<double>& offset_Nm) {
  TorqueCheck c;
  const robot::RneaModel<double> model = robot::make_rnea_model<double>(desc);
  robot::RneaData<double> data;
  robot::Regressor<double> y;
  JointVec<double> sq = JointVec<double>::Zero();
  for (std::size_t i = 0; i < s.q.size(); ++i) {
    sample_regressor(model, data, s, i, y);
    const JointVec<double> tau = y * pi + offset_Nm;
    sq += (tau - s.tau[i]).cwiseAbs2();
    c.peak_measured_Nm = c.peak_measured_Nm.cwiseMax(s.tau[i].cwiseAbs());
  }
  if (!s.q.empty()) {
    c.rms_error_Nm = (sq / static_cast<double>(s.q.size())).cwiseSqrt();
  }
  for (Eigen::Index j = 0; j < kNe; ++j) {
    c.rel_rms_error(j) =
        c.peak_measured_Nm(j) > 0.0 ? c.rms_error_Nm(j) / c.peak_measured_Nm(j) : 0.0;
  }
  return c;
}

TorqueCheck predict_torque(const robot::Description& desc, const robot::ModelParams& pi,
                           const Samples& s, const JointVec<double>& offset_Nm) {
  return predict_torque(desc, pi.model(), s, offset_Nm);
}

// --- tracking comparison
// ----------------------------------------------------------------------

double sum_max_error_rad(const MethodMetrics& m) {
  double s = 0.0;
  for (double e : m.max_abs_error_rad)
    s += e;
  return s;
}

double sum_rms_error_rad(const MethodMetrics& m) {
  double s = 0.0;
  for (double e : m.rms_error_rad)
    s += e;
  return s;
}

double improvement_share(double e_gravity, double e_model, double e_truth) {
  const double full = e_gravity - e_truth;
  if (!(std::abs(full) > 0.0)) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  return (e_gravity - e_model) / full;
}

std::string model_comparison_markdown(const MethodMetrics& gravity,
                                      const std::vector<ModelRun>& complete_runs) {
  std::string r;
  char buf[512];
  r += "## Controller model: nominal (CAD) vs identified vs plant truth\n\n";
  r += "`complete` run with three dynamics models in the controller; the "
       "baseline is `gravity` "
       "of the same run set. E = sum over the six joints of the max |q* − q| "
       "(the paper's "
       "measure) and of the RMS error, start to stop. Share = (E_gravity − "
       "E_model) / "
       "(E_gravity − E_truth): how much of the improvement over gravity that "
       "the true "
       "parameters reach this model reaches (the identified model is to reach "
       "≥ 90 %, docs/identification.md §7).\n\n";
  r += "| model | max \\|e\\| per joint (mrad) | Σ max \\|e\\| (mrad) | share (max) | "
       "Σ RMS (mrad) | "
       "share (RMS) |\n|---|---|---|---|---|---|\n";
  const double gmax = sum_max_error_rad(gravity);
  const double grms = sum_rms_error_rad(gravity);
  const ModelRun* truth = nullptr;
  for (const ModelRun& m : complete_runs) {
    if (m.label == "plant truth")
      truth = &m;
  }
  auto row = [&](const std::string& label, const MethodMetrics& m) {
    std::string per;
    for (double e : m.max_abs_error_rad) {
      std::snprintf(buf, sizeof buf, "%s%.2f", per.empty() ? "" : " ", e * 1e3);
      per += buf;
    }
    std::string share_max = "–", share_rms = "–";
    if (truth != nullptr && label != "gravity") {
      std::snprintf(
          buf, sizeof buf, "%.1f %%",
          100.0 * improvement_share(gmax, sum_max_error_rad(m), sum_max_error_rad(truth->metrics)));
      share_max = buf;
      std::snprintf(
          buf, sizeof buf, "%.1f %%",
          100.0 * improvement_share(grms, sum_rms_error_rad(m), sum_rms_error_rad(truth->metrics)));
      share_rms = buf;
    }
    std::snprintf(buf, sizeof buf, "| %s | %s | %.2f | %s | %.3f | %s |\n", label.c_str(),
                  per.c_str(), sum_max_error_rad(m) * 1e3, share_max.c_str(),
                  sum_rms_error_rad(m) * 1e3, share_rms.c_str());
    r += buf;
  };
  row("gravity", gravity);
  for (const ModelRun& m : complete_runs) {
    row("complete, " + m.label, m.metrics);
  }
  r += "\n";
  return r;
}

}  // namespace ffdrive::sim
