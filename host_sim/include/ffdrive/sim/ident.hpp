#pragma once
// Dynamic parameter identification (host only), after Gautier (the paper's ref. [18]) and
// Swevers' periodic excitation: docs/identification.md describes every step and value.
//
//   Excitation  optimise_excitation(desc, bp, opt)     finite Fourier series per joint, inside
//               Table 1, qd/qdd limits and a torque margin, minimum cond of the column-scaled
//               base regressor (+ offsets)
//   IdentData   run_excitation(exc, run_opt, &msg)      the firmware's controller tracks it on
//               the Simbody plant in lockstep; motor encoders and measured motor torque × N
//   Samples     process(data, proc_opt)                 zero-phase low-pass (forward-backward),
//               central differences, decimation
//   Identified  identify(bp, desc, samples, opt)        OLS, then WLS (per-joint weights 1/σ_j)
//               for the base parameters + one torque offset per joint; the run's known payload
//               subtracted (linear in the parameters); physical-consistency check of the arm's
//               standard-parameter set that reproduces the arm's beta
//   TorqueCheck predict_torque(model, samples)          relative RMS torque error per joint
//
// Angles in rad; torques on the joint side in N·m (motor torque × gear ratio).

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "ffdrive/control/config.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/payload.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "ffdrive/sim/base_params.hpp"
#include "ffdrive/sim/log.hpp"
#include "ffdrive/sim/metrics.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::sim {

// --- excitation -------------------------------------------------------------------------------

struct ExcitationOptions {
  double base_frequency_Hz = 0.2;  // period 5 s: one period holds every harmonic exactly
  int harmonics = 5;               // highest harmonic 1 Hz, well below the 30 Hz gear modes
  int periods = 3;                 // the run repeats the period (averages noise)
  double velocity_fraction = 0.6;  // of each joint's qd_max
  // Acceleration bound per joint [rad/s²]: a fraction of qdd_max keeps the elastic gears quiet.
  double acceleration_fraction = 0.12;
  double range_fraction = 0.8;   // of each joint's half range of Table 1 about its centre
  double torque_fraction = 0.6;  // of the peak joint torque, nominal model
  int iterations = 300;          // (1+1)-evolution strategy steps
  int samples_per_period = 400;  // states the condition number is computed on
  std::uint64_t seed = 1;
};

struct Excitation {
  double base_frequency_Hz = 0.2;
  int harmonics = 5;
  int periods = 3;
  JointVec<double> q0_rad = JointVec<double>::Zero();  // constant term
  // q_j(t) = q0_j + sum_k a_jk/(w k) sin(w k t) - b_jk/(w k) cos(w k t),  w = 2 pi f
  // (a, b are velocity amplitudes, rad/s). sum_k a_jk = 0 and sum_k k b_jk = 0: the run starts
  // and ends at rest (q̇ = q̈ = 0 at t = 0 and at every period).
  Eigen::MatrixXd a, b;                   // kNumJoints x harmonics
  double condition_number = 0.0;          // cond of the column-scaled base regressor (+ offsets)
  double initial_condition_number = 0.0;  // the optimiser's starting point
  double period_s() const { return 1.0 / base_frequency_Hz; }
  double duration_s() const { return periods * period_s(); }
  void eval(double t_s, JointVec<double>& q, JointVec<double>& qd, JointVec<double>& qdd) const;
  // One point per 1 ms tick over duration_s(), the first at t = 0 and the last at duration_s().
  std::vector<JointVec<double>> joint_points() const;
};

struct ExcitationPeaks {
  JointVec<double> q_min_rad, q_max_rad, qd_abs_max_rad_s, qdd_abs_max_rad_s2, tau_abs_max_Nm;
};
// Extremes over one period (1 ms grid), torque from the nominal model.
ExcitationPeaks excitation_peaks(const Excitation& e, const robot::Description& desc);

// Condition number of the column-scaled stacked [Y_B  I_offsets] over `samples` states of one
// period (each column scaled to unit norm).
double excitation_condition(const Excitation& e, const robot::Description& desc,
                            const BaseParams& bp, int samples);

Excitation optimise_excitation(const robot::Description& desc, const BaseParams& bp,
                               const ExcitationOptions& opt);

// --- data run ---------------------------------------------------------------------------------

struct RunOptions {
  std::uint64_t seed = 1;  // plant perturbation and sensor noise (same meaning as ffdrive-sim)
  // The payload the run is made with (the nominal shape at this mass, sim::payload_from_mass):
  // mounted on the plant AND told to the controller — an integrator identifies with a known
  // payload — and recorded in the data, so that identify() can subtract it.
  double payload_kg = 3.0;
  control::Method method = control::Method::kComplete;  // nominal (CAD) model tracks
  // The plant's current loop reports its exact output; a real drive measures current with
  // noise. White Gaussian noise of this fraction of each motor's rated torque is added.
  double torque_noise_fraction = 0.01;
  std::uint64_t noise_seed = 0x1D5EEDull;
  bool progress = false;
};

// One row per 1 ms tick while the controller tracks: what the drive measures.
struct IdentData {
  // The payload mounted during the run, when known (the data file's "# payload" line).
  bool payload_known = false;
  robot::Payload payload;
  std::vector<double> time_s;
  std::vector<JointVec<double>> q_rad;   // decoded from the motor encoders (joint units)
  std::vector<JointVec<double>> tau_Nm;  // measured motor torque × gear ratio (+ noise)
};

// Runs the joint points on the plant (lockstep, firmware controller). Empty data and a message
// when the run did not complete.
IdentData run_points(const std::vector<JointVec<double>>& points, const RunOptions& opt,
                     std::string* message);
IdentData run_excitation(const Excitation& e, const RunOptions& opt, std::string* message);
// The same data run over SocketCAN (vcan0, can0, ...): this process is the firmware node (the
// session of sim/can_session.hpp: SYNC, double controller, lockstep), `ffdrive-plant --can IF
// --torque-actual --excitation FILE` the six-axis drive; the measured motor torque arrives in
// the drive's TPDO2 (0x281, docs/protocol.md) at 1 µN·m resolution, the encoders in its
// feedback. The same rows and the same added noise as run_points. Empty data and a message
// when the bus or the run failed (no drive, no torque actual, a fault).
struct CanRunReport {
  std::uint32_t ticks = 0;
  std::uint32_t torque_frames = 0;  // ticks with the torque actual of their SYNC
  std::uint32_t rejected = 0;       // frames refused by the codec
  std::uint32_t stale = 0;          // feedback / torque for an older SYNC
  double rtt_mean_us = 0.0, rtt_max_us = 0.0;
};
IdentData run_points_over_can(const std::string& ifname,
                              const std::vector<JointVec<double>>& points, const RunOptions& opt,
                              std::string* message, CanRunReport* report = nullptr);
// The same rows from an experiment log (holding, tracking, stopping), noise added as in opt.
IdentData ident_data_from_log(const Log& log, const robot::Description& desc,
                              const RunOptions& opt);

// --- processing -------------------------------------------------------------------------------

struct ProcessOptions {
  double cutoff_Hz = 10.0;  // zero-phase 2nd-order Butterworth, run forward and backward
  int decimation = 10;      // keep every 10th sample (100 Hz), after the low-pass
  double trim_s = 0.3;      // drop filter edges at both ends
  // Elastic gears: the encoders see the rotor, the links lag it by the gear deflection
  // delta = theta - q, d delta' + k delta = tau_gear (the description's k, d). With it on, the
  // link angle is estimated as q = theta - delta, tau_gear = tau - IA theta'' - F(theta') from the
  // CAD armature and friction, and the rigid-body part of the model is evaluated on q while
  // armature and friction stay on the rotor (theta). Off: q = theta (rigid arm).
  bool deflection_compensation = true;
};

// One processed sample per row: link-side q (rigid-body part) and rotor-side theta (armature,
// friction), both in joint units; the two are equal without deflection compensation.
struct Samples {
  bool payload_known = false;  // from IdentData
  robot::Payload payload;
  double sample_period_s = 0.0;
  std::vector<double> time_s;
  std::vector<JointVec<double>> q, qd, qdd;                    // link (estimated)
  std::vector<JointVec<double>> q_motor, qd_motor, qdd_motor;  // rotor (encoders)
  std::vector<JointVec<double>> tau;                           // measured, filtered
};

// Zero-phase low-pass: the metrics' Butterworth section forward, then backward.
std::vector<double> filtfilt(const std::vector<double>& x, double cutoff_Hz, double sample_Hz);
Samples process(const IdentData& data, const ProcessOptions& opt,
                const robot::Description& desc = robot::nominal());

// Regressor of one sample: rigid-body columns at the link state, armature and friction columns
// at the rotor state (tau = Y pi).
void sample_regressor(const robot::RneaModel<double>& model, robot::RneaData<double>& data,
                      const Samples& s, std::size_t i, robot::Regressor<double>& y);

// --- least squares ----------------------------------------------------------------------------

struct LinkConsistency {
  double mass_kg = 0.0;
  double min_pseudo_inertia_eig = 0.0;  // smallest eigenvalue of the 4x4 pseudo-inertia
  bool ok = false;
};

struct Consistency {
  std::array<LinkConsistency, kNumJoints> links{};
  std::array<bool, kNumJoints> drive_ok{};  // armature > 0, FC >= 0, FV >= 0
  bool all_ok = false;
  std::string summary;  // one line; names the failing links/drives
};

// Physical consistency of a standard vector: per link mass > 0 and the pseudo-inertia
// [[tr(I)/2·1 − I, h], [hᵀ, m]] positive definite (I about the link origin), which is
// equivalent to a positive-definite inertia about the COM that satisfies the triangle
// inequalities; per drive armature > 0 and non-negative Coulomb and viscous friction.
Consistency check_consistency(const robot::StdParams& pi);

// A standard vector reproducing beta exactly (to_base(pi) == beta) that is closest, in
// parameter-relative terms, to `prior` (the CAD values): the unidentifiable directions take the
// CAD values, which keeps masses and inertias physical when beta is.
robot::StdParams consistent_completion(const BaseParams& bp, const Eigen::VectorXd& beta,
                                       const robot::StdParams& prior);

// Physically consistent fit: the standard parameters are parametrised so every link is physical
// by construction (pseudo-inertia J = L Lᵀ, L lower-triangular; armature, Coulomb and viscous
// as squares), and fitted by Levenberg-Marquardt to the WLS estimate in its own metric
// (chi² = (β(π) − β̂)ᵀ F (β(π) − β̂), F the information matrix of β̂), plus a weak pull to the CAD
// values, chi² units per 100 % deviation, that fixes the unidentifiable directions.
struct ConsistentFit {
  robot::StdParams pi = robot::StdParams::Zero();
  Eigen::VectorXd beta;      // to_base(pi)
  double chi2_increase = 0;  // (β − β̂)ᵀ F (β − β̂): what consistency costs the fit
  int iterations = 0;
};
ConsistentFit consistent_fit(const BaseParams& bp, const Eigen::VectorXd& beta_hat,
                             const Eigen::MatrixXd& information, const robot::StdParams& prior,
                             double prior_weight = 0.1);

struct IdentifyOptions {
  bool weighted = true;  // WLS with per-joint weights from the OLS residual
  // Write the physically consistent fit to `pi` when the unconstrained completion is not
  // consistent (pi then reproduces consistent.beta instead of beta).
  bool enforce_consistency = true;
};

// What the data measure is the arm WITH the run's payload: beta and beta_ols are the base
// parameters of that whole (comparable with to_base(standard_parameters(description with the
// run's payload))). A known payload (Samples::payload_known) is then subtracted — exactly, the
// model is linear in link 6's parameters: beta_arm() = beta − beta_payload — and everything
// about the standard vector (pi.arm, consistency, unconstrained, consistent) is of the ARM alone,
// completed towards the CAD arm (robot::arm_parameters). Without a known payload nothing is
// subtracted and pi is the whole model, flagged payload_lumped.
struct Identified {
  Eigen::VectorXd beta;      // base parameters, measured: arm + the run's payload
  Eigen::VectorXd beta_ols;  // first (ordinary) step
  Eigen::VectorXd beta_std;  // standard deviation of each (the same for the arm's)
  bool payload_known = false;
  robot::Payload payload;        // subtracted (the run's), none when unknown
  Eigen::VectorXd beta_payload;  // to_base of the payload alone on link 6 (zero when unknown)
  Eigen::VectorXd beta_arm() const { return beta - beta_payload; }
  JointVec<double> offset_Nm = JointVec<double>::Zero();
  JointVec<double> offset_std_Nm = JointVec<double>::Zero();
  JointVec<double> residual_rms_Nm = JointVec<double>::Zero();  // per joint, after WLS
  JointVec<double> weight = JointVec<double>::Ones();           // 1/σ_j used
  int rows = 0;
  double condition_number = 0.0;  // of the column-scaled weighted observation matrix
  Eigen::MatrixXd information;    // of beta (offsets eliminated), inverse covariance
  // Standard parameters for the firmware: the arm — the completion of beta_arm() nearest the CAD
  // arm when that is physical, else the consistent fit (see consistent_used) — and the payload
  // as load data (params::ParamSet::from(id, pi, flags) writes both).
  robot::ModelParams pi;
  Consistency consistency;    // of pi.arm
  Consistency unconstrained;  // of the completion of beta_arm() itself
  ConsistentFit consistent;   // the consistent fit of the arm (always computed; beta: the arm's)
  bool consistent_used = false;
};

Identified identify(const BaseParams& bp, const robot::Description& desc, const Samples& s,
                    const IdentifyOptions& opt = {});

// --- torque prediction ------------------------------------------------------------------------

struct TorqueCheck {
  JointVec<double> rms_error_Nm = JointVec<double>::Zero();
  JointVec<double> peak_measured_Nm = JointVec<double>::Zero();
  JointVec<double> rel_rms_error = JointVec<double>::Zero();  // rms error / peak |measured|
};

// Predicted torque Y(q, qd, qdd)·pi (+ offsets) against the measured one, per joint.
TorqueCheck predict_torque(const robot::Description& desc, const robot::StdParams& pi,
                           const Samples& s, const JointVec<double>& offset_Nm);
// The same with the arm and its payload (pi.model()).
TorqueCheck predict_torque(const robot::Description& desc, const robot::ModelParams& pi,
                           const Samples& s, const JointVec<double>& offset_Nm);

// --- tracking comparison of controller models (docs/identification.md §7) ---------------------

// Sum over joints of the max |q* − q| (the paper's measure), start to stop.
double sum_max_error_rad(const MethodMetrics& m);
double sum_rms_error_rad(const MethodMetrics& m);
// (E_gravity − E_model) / (E_gravity − E_truth): the share of the tracking improvement over
// gravity compensation that `complete` with the true parameters reaches.
double improvement_share(double e_gravity, double e_model, double e_truth);

// Markdown section: complete with nominal (CAD), identified and true parameters against gravity.
struct ModelRun {
  std::string label;  // "nominal (CAD)", "identified", "plant truth"
  MethodMetrics metrics;
};
std::string model_comparison_markdown(const MethodMetrics& gravity,
                                      const std::vector<ModelRun>& complete_runs);

}  // namespace ffdrive::sim
