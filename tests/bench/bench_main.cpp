// ffdrive_bench: the control tick and its stages on the host, beside KDL and Simbody (the
// performance goals of docs/performance.md).
//
// Every model is built from the one robot description. Before any timing, main() checks that
// the models agree on the states the benchmarks use -- KDL and Simbody against the firmware's
// double RNEA to 1e-9 N m, float and fixed point against double to stated tolerances, the IK
// against the joint angles its poses came from, each tick benchmark tracking without a fault --
// and exits non-zero if one does not. The goals of docs/performance.md are ratios computed by
// scripts/bench_table.py from one run's JSON, not pass/fail timings here.
//
// Rigid-body comparison: KDL and Simbody have no rotor inertia or joint friction, so the three
// BM_Rnea_* of the comparison run on make_rigid_description(nominal()) -- armature and friction
// zero. The firmware's RNEA still evaluates both terms (with zero coefficients): same code path
// and cost as with the nominal parameters.
#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "baselines.hpp"
#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/feedforward.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/fixed/fixed.hpp"
#include "ffdrive/math.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/ik.hpp"
#include "ffdrive/robot/kinematics.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "ffdrive/traj/angle_q28.hpp"
#include "ffdrive/traj/diff_window.hpp"
#include "ffdrive/variant.hpp"

using namespace ffdrive;
using Fixed = M3Scalar;  // the M3 variant's scalar, Q15.16 (the benchmarks' "fixed")

namespace {

constexpr double kPi = 3.14159265358979323846;

// Agreement required before timing.
constexpr double kBaselineTol_Nm = 1e-9;  // double vs double: same physics, rounding only
// float: ~1e-7 relative rounding through six links and sin/cos; 1e-5 of the state's largest
// torque leaves a factor ~5 over what was measured (1.9e-6).
constexpr double kFloatRelTol = 1e-5;
// Q15.16 in normalised units (docs/fixed-point.md): the fixed-point tests allow 0.2 % of rated
// torque; this bound is 0.2 % of the smallest joint's (J6, 8 N m) on every joint.
constexpr double kFixedTol_Nm = 0.016;
constexpr double kIkTol_rad = 1e-9;
constexpr double kNoLimit = 1e300;  // an informative entry of the check list, not a check

// ---- states ---------------------------------------------------------------------------------

constexpr std::size_t kNumStates = 64;  // cycled through, so no call sees the same input twice

struct State {
  JointVec<double> q, qd, qdd;
};

// Random states inside Table 1 (5 % away from each limit), at up to the description's joint
// speed and up to 20 % of its planning acceleration (the gate path's order of magnitude).
const std::vector<State>& states() {
  static const std::vector<State> kStates = [] {
    const auto& d = robot::nominal();
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    std::vector<State> s(kNumStates);
    for (auto& x : s) {
      for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(kNumJoints); ++j) {
        const double mid = 0.5 * (d.q_min_rad(j) + d.q_max_rad(j));
        const double half = 0.45 * (d.q_max_rad(j) - d.q_min_rad(j));
        x.q(j) = mid + half * u(rng);
        x.qd(j) = d.qd_max_rad_s(j) * u(rng);
        x.qdd(j) = 0.2 * d.qdd_max_rad_s2(j) * u(rng);
      }
    }
    return s;
  }();
  return kStates;
}

template <typename S>
struct StatesS {
  std::vector<JointVec<S>> q, qd, qdd;
};

template <typename S>
const StatesS<S>& states_as() {
  static const StatesS<S> kS = [] {
    StatesS<S> r;
    for (const State& x : states()) {
      r.q.push_back(x.q.cast<S>());
      r.qd.push_back(x.qd.cast<S>());
      r.qdd.push_back(x.qdd.cast<S>());
    }
    return r;
  }();
  return kS;
}

const robot::Description& rigid() {
  static const robot::Description kRigid = bench::make_rigid_description(robot::nominal());
  return kRigid;
}

template <typename S>
const robot::RneaModel<S>& rigid_model() {
  static const robot::RneaModel<S> kModel = robot::make_rnea_model<S>(rigid());
  return kModel;
}

// ---- RNEA -----------------------------------------------------------------------------------

// Through the tick's feedforward stage (SI in and out; for Q15.16 the normalised units'
// conversion and input limits included, for double and float a direct call).
template <typename S>
void BM_Rnea_ffdrive(benchmark::State& st) {
  control::Feedforward<S> ff(rigid_model<S>());
  const StatesS<S>& s = states_as<S>();
  std::size_t i = 0;
  for (auto _ : st) {
    const auto& tau = ff.total(s.q[i], s.qd[i], s.qdd[i]);
    benchmark::DoNotOptimize(tau.data());
    benchmark::ClobberMemory();
    i = (i + 1) % kNumStates;
  }
}

void BM_Rnea_ffdrive_double(benchmark::State& st) {
  BM_Rnea_ffdrive<double>(st);
}
void BM_Rnea_ffdrive_float(benchmark::State& st) {
  BM_Rnea_ffdrive<float>(st);
}
void BM_Rnea_ffdrive_fixed(benchmark::State& st) {
  BM_Rnea_ffdrive<Fixed>(st);
}

// The generic recursion (full 3x3 rotations, robot::generic): the reference the DH-structured
// one is tested against, timed in the same run to show what the structure buys.
void BM_RneaGeneric_ffdrive_double(benchmark::State& st) {
  const auto& m = rigid_model<double>();
  robot::RneaData<double> data;
  const StatesS<double>& s = states_as<double>();
  std::size_t i = 0;
  for (auto _ : st) {
    const auto& tau = robot::generic::inverse_dynamics(m, data, s.q[i], s.qd[i], s.qdd[i]);
    benchmark::DoNotOptimize(tau.data());
    benchmark::ClobberMemory();
    i = (i + 1) % kNumStates;
  }
}

// The split call (inertial, Coriolis, gravity and friction apart: three passes on one set of
// link angles): what the logs' Controller::feedforward_terms pays; the tick runs one chain.
void BM_RneaTerms_ffdrive_double(benchmark::State& st) {
  const auto& m = rigid_model<double>();
  robot::RneaData<double> data;
  const StatesS<double>& s = states_as<double>();
  std::size_t i = 0;
  for (auto _ : st) {
    const auto& t = robot::inverse_dynamics_terms(m, data, s.q[i], s.qd[i], s.qdd[i]);
    benchmark::DoNotOptimize(t.total.data());
    benchmark::ClobberMemory();
    i = (i + 1) % kNumStates;
  }
}

template <typename Baseline>
void run_baseline(benchmark::State& st, Baseline& b) {
  const StatesS<double>& s = states_as<double>();
  std::size_t i = 0;
  for (auto _ : st) {
    const auto& tau = b.inverse_dynamics(s.q[i], s.qd[i], s.qdd[i]);
    benchmark::DoNotOptimize(tau.data());
    benchmark::ClobberMemory();
    i = (i + 1) % kNumStates;
  }
}

void BM_Rnea_KDL(benchmark::State& st) {
  bench::KdlInverseDynamics kdl(rigid());
  run_baseline(st, kdl);
}

void BM_Rnea_Simbody(benchmark::State& st) {
  bench::SimbodyInverseDynamics sb(rigid());
  run_baseline(st, sb);
}

void BM_Gravity_ffdrive_double(benchmark::State& st) {
  const auto model = robot::make_rnea_model<double>(robot::nominal());
  robot::RneaData<double> data;
  const StatesS<double>& s = states_as<double>();
  std::size_t i = 0;
  for (auto _ : st) {
    const auto& g = robot::gravity(model, data, s.q[i]);
    benchmark::DoNotOptimize(g.data());
    benchmark::ClobberMemory();
    i = (i + 1) % kNumStates;
  }
}

// Diagnostics that explain the RNEA's cost (not goals): the twelve sin/cos of the link
// rotations (KDL pays them too) and the six smooth-sign friction terms (KDL and Simbody have
// none; ours runs them even with zero coefficients).
void BM_SinCos6_double(benchmark::State& st) {
  const StatesS<double>& s = states_as<double>();
  std::size_t i = 0;
  for (auto _ : st) {
    double acc = 0.0;
    for (Eigen::Index j = 0; j < 6; ++j)
      acc += math::sin(s.q[i](j)) + math::cos(s.q[i](j));
    benchmark::DoNotOptimize(acc);
    i = (i + 1) % kNumStates;
  }
}

void BM_Friction6_ffdrive_double(benchmark::State& st) {
  const auto& m = rigid_model<double>();
  const StatesS<double>& s = states_as<double>();
  std::size_t i = 0;
  for (auto _ : st) {
    double acc = 0.0;
    for (Eigen::Index j = 0; j < 6; ++j)
      acc += robot::friction_torque(m, j, s.qd[i](j));
    benchmark::DoNotOptimize(acc);
    i = (i + 1) % kNumStates;
  }
}

// ---- a periodic joint trajectory for the difference window, the IK and the tick ---------------

constexpr std::size_t kPeriod_ticks = 1000;  // 1 s at 1 kHz, exactly periodic in ticks

// q_j(t) = pose_j - A_j cos(2 pi t / 1 s): every joint moving, at most 3.8 rad/s and 24 rad/s^2,
// inside Table 1 and the description's limits, torques below the peaks. It starts at rest (a
// trajectory starting at speed would be an acceleration step the encoder checks reject).
JointVec<double> trajectory_point(std::size_t k) {
  JointVec<double> pose, amp;
  pose << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  amp << 0.4, 0.3, 0.3, 0.5, 0.4, 0.6;
  const double t = 2.0 * kPi * static_cast<double>(k) / static_cast<double>(kPeriod_ticks);
  return pose - amp * std::cos(t);
}

const std::vector<traj::QueuedPoint>& trajectory_q28() {
  static const std::vector<traj::QueuedPoint> kPoints = [] {
    std::vector<traj::QueuedPoint> p(kPeriod_ticks);
    for (std::size_t k = 0; k < kPeriod_ticks; ++k) {
      if (traj::rad_to_q28(trajectory_point(k), p[k].q_q28) != traj::AngleStatus::kOk)
        std::abort();
      p[k].last = false;  // never ends: the benchmark can run any number of ticks
    }
    return p;
  }();
  return kPoints;
}

void BM_Difference5(benchmark::State& st) {
  traj::DiffWindow<float> w(static_cast<float>(kTick_s));
  traj::DiffOutput<float> out;
  const auto& pts = trajectory_q28();
  std::size_t k = 0;
  for (; k < 8; ++k)
    w.step(&pts[k], out);
  if (out.rule != traj::DiffRule::kCentral) {
    st.SkipWithError("difference window not on the five-point rule");
    return;
  }
  for (auto _ : st) {
    w.step(&pts[k], out);
    benchmark::DoNotOptimize(out.qdd_rad_s2.data());
    benchmark::ClobberMemory();
    k = k + 1 == kPeriod_ticks ? 0 : k + 1;
  }
}

struct IkCase {
  robot::Pose<double> tool;
  JointVec<double> q_near, q_expected;
};

// Tool poses of consecutive trajectory points, solved from the previous point (as the planner
// does per interpolation point).
const std::vector<IkCase>& ik_cases() {
  static const std::vector<IkCase> kCases = [] {
    std::vector<IkCase> c(kNumStates);
    for (std::size_t i = 0; i < kNumStates; ++i) {
      const std::size_t k = i * (kPeriod_ticks / kNumStates);
      c[i].q_expected = trajectory_point(k + 1);
      c[i].q_near = trajectory_point(k);
      c[i].tool = robot::forward_kinematics(robot::nominal(), c[i].q_expected);
    }
    return c;
  }();
  return kCases;
}

void BM_Ik(benchmark::State& st) {
  const auto& d = robot::nominal();
  const auto& c = ik_cases();
  JointVec<double> q;
  std::size_t i = 0;
  for (auto _ : st) {
    const robot::IkStatus s = robot::ik_nearest(d, c[i].tool, c[i].q_near, q);
    benchmark::DoNotOptimize(s);
    benchmark::DoNotOptimize(q.data());
    benchmark::ClobberMemory();
    i = (i + 1) % kNumStates;
  }
}

// ---- the tick -------------------------------------------------------------------------------

// A free-running cycle counter for the stage timers (cheap: one increment per read).
struct CountingClock {
  std::uint32_t cycles = 0;
  std::uint32_t cycle_count() { return ++cycles; }
};

// The controller tracking the periodic trajectory, one point queued per tick, encoders reading
// exactly the point being tracked (a perfectly following arm: the tick's cost does not depend
// on the size of the error, and no limit or following-error fault can fire).
template <typename S>
class TickRig {
 public:
  explicit TickRig(control::Method method)
      : model_(robot::make_rnea_model<S>(robot::nominal())),
        ctrl_(make_cfg(method), model_),
        points_(trajectory_q28()) {
    const auto& d = robot::nominal();
    encoder_.resize(kPeriod_ticks);
    for (std::size_t k = 0; k < kPeriod_ticks; ++k) {
      for (std::size_t j = 0; j < kNumJoints; ++j) {
        const double counts_per_rad =
            d.drives[j].gear_ratio * d.drives[j].encoder_counts_per_rev / (2.0 * kPi);
        const double q = traj::q28_to_rad<double>(points_[k].q_q28(static_cast<Eigen::Index>(j)));
        encoder_[k][j] =
            static_cast<std::uint32_t>(static_cast<std::int32_t>(std::llround(q * counts_per_rad)));
      }
    }
  }

  // Boot, enable, queue, start, and find which queued point the tick tracks. False (with a
  // reason) when the controller does not reach steady tracking.
  bool start(std::string& why) {
    in_.encoder_raw = encoder_[0];
    tick();
    if (ctrl_.enable() != control::Refusal::kNone) {
      why = "enable refused";
      return false;
    }
    for (int i = 0; i < 5; ++i)
      tick();
    for (; pushed_ < kQueued; ++pushed_)
      ctrl_.queue().push(points_[pushed_ % kPeriod_ticks]);
    if (ctrl_.start() != control::Refusal::kNone) {
      why = "start refused";
      return false;
    }
    // Warm-up with the arm reading the previous tick's reference; afterwards the index of the
    // tracked point behind the newest queued one is constant (queue depth + window lookahead).
    std::size_t tracked = 0;
    for (int i = 0; i < 50; ++i) {
      push();
      in_.encoder_raw = encoder_[tracked];
      tick();
      tracked = nearest_point(ctrl_.status().q_ref_rad);
    }
    lag_ = pushed_ - tracked;
    for (int i = 0; i < 50; ++i) {
      step();
      if (nearest_point(ctrl_.status().q_ref_rad) != (pushed_ - lag_) % kPeriod_ticks) {
        why = "tracked point not at a constant lag";
        return false;
      }
    }
    return healthy(why);
  }

  // One timed iteration: the producer queues the next point, the drives latch the counts of
  // the point being tracked, the tick runs.
  const control::TickOutput<S>& step() {
    push();
    in_.encoder_raw = encoder_[(pushed_ - lag_) % kPeriod_ticks];
    return tick();
  }

  bool healthy(std::string& why) const {
    const auto& s = ctrl_.status();
    if (ctrl_.state() != control::State::kTracking) {
      why = "controller left kTracking";
      return false;
    }
    if (s.faults != 0u || s.fault_history != 0u) {
      why = "controller fault";
      return false;
    }
    if (s.saturated_ticks != 0u) {
      why = "torque saturated";
      return false;
    }
    return true;
  }

  const control::Controller<S>& controller() const { return ctrl_; }

 private:
  static constexpr std::size_t kQueued = 8;  // points ahead in the queue (of 256)

  static control::ControllerConfig<S> make_cfg(control::Method method) {
    const auto& d = robot::nominal();
    const auto gd = control::place_gains<double>(d, trajectory_point(0));
    control::Gains<S> g;
    g.kp_Nm_per_rad = gd.kp_Nm_per_rad.template cast<S>();
    g.kd_Nms_per_rad = gd.kd_Nms_per_rad.template cast<S>();
    return control::make_config<S>(d, g, method);
  }

  void push() {
    if (ctrl_.queue().push(points_[pushed_ % kPeriod_ticks]) == traj::RingStatus::kOk)
      ++pushed_;
  }

  const control::TickOutput<S>& tick() {
    in_.tick = tick_++;
    return ctrl_.tick(in_, clock_);
  }

  std::size_t nearest_point(const JointVec<S>& q_ref) const {
    std::size_t best = 0;
    double best_d = 1e300;
    for (std::size_t k = 0; k < kPeriod_ticks; ++k) {
      const JointVec<double> diff =
          traj::q28_to_rad<double>(points_[k].q_q28) - q_ref.template cast<double>();
      const double dist = diff.squaredNorm();
      if (dist < best_d) {
        best_d = dist;
        best = k;
      }
    }
    return best;
  }

  robot::RneaModel<S> model_;  // before ctrl_: the constants it copies at construction
  control::Controller<S> ctrl_;
  const std::vector<traj::QueuedPoint>& points_;
  std::vector<std::array<std::uint32_t, kNumJoints>> encoder_;
  control::TickInput in_;
  CountingClock clock_;
  std::uint32_t tick_ = 0;
  std::size_t pushed_ = 0;
  std::size_t lag_ = 0;
};

template <typename S>
void run_tick(benchmark::State& st, control::Method method) {
  TickRig<S> rig(method);
  std::string why;
  if (!rig.start(why)) {
    st.SkipWithError(why.c_str());
    return;
  }
  for (auto _ : st) {
    const auto& out = rig.step();
    benchmark::DoNotOptimize(out.motor_torque_Nm.data());
    benchmark::ClobberMemory();
  }
  if (!rig.healthy(why))
    st.SkipWithError(why.c_str());
}

void BM_Tick_pd_float(benchmark::State& st) {
  run_tick<float>(st, control::Method::kPd);
}
void BM_Tick_gravity_float(benchmark::State& st) {
  run_tick<float>(st, control::Method::kGravity);
}
void BM_Tick_complete_float(benchmark::State& st) {
  run_tick<float>(st, control::Method::kComplete);
}
void BM_Tick_pd_fixed(benchmark::State& st) {
  run_tick<Fixed>(st, control::Method::kPd);
}
void BM_Tick_gravity_fixed(benchmark::State& st) {
  run_tick<Fixed>(st, control::Method::kGravity);
}
void BM_Tick_complete_fixed(benchmark::State& st) {
  run_tick<Fixed>(st, control::Method::kComplete);
}

BENCHMARK(BM_Rnea_ffdrive_double);
BENCHMARK(BM_Rnea_ffdrive_float);
BENCHMARK(BM_Rnea_ffdrive_fixed);
BENCHMARK(BM_RneaGeneric_ffdrive_double);
BENCHMARK(BM_RneaTerms_ffdrive_double);
BENCHMARK(BM_Rnea_KDL);
BENCHMARK(BM_Rnea_Simbody);
BENCHMARK(BM_Gravity_ffdrive_double);
BENCHMARK(BM_Tick_pd_float);
BENCHMARK(BM_Tick_gravity_float);
BENCHMARK(BM_Tick_complete_float);
BENCHMARK(BM_Tick_pd_fixed);
BENCHMARK(BM_Tick_gravity_fixed);
BENCHMARK(BM_Tick_complete_fixed);
BENCHMARK(BM_Difference5);
BENCHMARK(BM_Ik);
BENCHMARK(BM_SinCos6_double);
BENCHMARK(BM_Friction6_ffdrive_double);

// ---- agreement checks before timing ---------------------------------------------------------

struct Check {
  const char* name;
  double worst;
  double tol;
  const char* unit;
};

// Largest |tau_S - tau_double| [N m] over the states; worst_rel: the same relative to each
// state's largest |tau|.
template <typename S>
double worst_vs_double(double& worst_rel) {
  const auto& md = rigid_model<double>();
  control::Feedforward<S> ff(rigid_model<S>());
  robot::RneaData<double> dd;
  const StatesS<S>& s = states_as<S>();
  double worst = 0.0;
  worst_rel = 0.0;
  for (std::size_t i = 0; i < kNumStates; ++i) {
    const State& x = states()[i];
    const JointVec<double> ref = robot::inverse_dynamics(md, dd, x.q, x.qd, x.qdd);
    const JointVec<S>& got = ff.total(s.q[i], s.qd[i], s.qdd[i]);
    const double scale = ref.cwiseAbs().maxCoeff();
    for (Eigen::Index j = 0; j < 6; ++j) {
      const double e = std::abs(static_cast<double>(got(j)) - ref(j));
      worst = std::max(worst, e);
      worst_rel = std::max(worst_rel, e / scale);
    }
  }
  return worst;
}

template <typename S>
int tick_rig_failure(control::Method method) {
  TickRig<S> rig(method);
  std::string why;
  if (!rig.start(why)) {
    std::printf("tick rig: %s\n", why.c_str());
    return 1;
  }
  for (int i = 0; i < 2000; ++i)
    rig.step();
  if (!rig.healthy(why)) {
    std::printf("tick rig: %s\n", why.c_str());
    return 1;
  }
  return 0;
}

// Every tick benchmark's rig reaches steady tracking and stays there, fault-free, for 2 s.
int tick_rig_failures() {
  int n = 0;
  for (const control::Method m :
       {control::Method::kPd, control::Method::kGravity, control::Method::kComplete}) {
    n += tick_rig_failure<float>(m) + tick_rig_failure<Fixed>(m);
  }
  return n;
}

// Returns false when any model disagrees; fills the checks for the JSON context.
bool check_agreement(std::vector<Check>& checks) {
  bench::KdlInverseDynamics kdl(rigid());
  bench::SimbodyInverseDynamics sb(rigid());
  const auto& md = rigid_model<double>();
  robot::RneaData<double> dd;
  double worst_kdl = 0.0, worst_sb = 0.0, max_tau = 0.0;
  for (const State& x : states()) {
    const JointVec<double> ref = robot::inverse_dynamics(md, dd, x.q, x.qd, x.qdd);
    max_tau = std::max(max_tau, ref.cwiseAbs().maxCoeff());
    worst_kdl =
        std::max(worst_kdl, (kdl.inverse_dynamics(x.q, x.qd, x.qdd) - ref).cwiseAbs().maxCoeff());
    worst_sb =
        std::max(worst_sb, (sb.inverse_dynamics(x.q, x.qd, x.qdd) - ref).cwiseAbs().maxCoeff());
  }
  checks.push_back({"largest |tau| over the states", max_tau, kNoLimit, "N m"});
  checks.push_back({"KDL vs ffdrive double", worst_kdl, kBaselineTol_Nm, "N m"});
  checks.push_back({"Simbody vs ffdrive double", worst_sb, kBaselineTol_Nm, "N m"});
  double rel = 0.0;
  worst_vs_double<float>(rel);
  checks.push_back({"float vs double (relative to largest |tau|)", rel, kFloatRelTol, "1"});
  fixed::reset_saturation_counters();
  const double worst_fixed = worst_vs_double<Fixed>(rel);
  checks.push_back({"fixed vs double", worst_fixed, kFixedTol_Nm, "N m"});
  checks.push_back({"fixed-point saturations",
                    static_cast<double>(fixed::saturation_counters().total()), 0.0, "count"});
  double worst_ik = 0.0;
  for (const IkCase& c : ik_cases()) {
    JointVec<double> q = JointVec<double>::Zero();
    if (robot::ik_nearest(robot::nominal(), c.tool, c.q_near, q) != robot::IkStatus::kOk) {
      worst_ik = 1e300;
      break;
    }
    worst_ik = std::max(worst_ik, (q - c.q_expected).cwiseAbs().maxCoeff());
  }
  checks.push_back({"IK vs the angles of its poses", worst_ik, kIkTol_rad, "rad"});
  checks.push_back(
      {"tick rigs not tracking after 2 s", static_cast<double>(tick_rig_failures()), 0.0, "count"});
  bool ok = true;
  for (const Check& c : checks) {
    const bool pass = c.worst <= c.tol;
    ok = ok && pass;
    if (c.tol >= kNoLimit) {
      std::printf("info  %-46s %.3g %s\n", c.name, c.worst, c.unit);
      continue;
    }
    std::printf("check %-46s %.3g %s (limit %.3g)%s\n", c.name, c.worst, c.unit, c.tol,
                pass ? "" : "  FAILED");
  }
  return ok;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<Check> checks;
  if (!check_agreement(checks)) {
    std::fprintf(stderr, "ffdrive_bench: models disagree, nothing timed\n");
    return 1;
  }
  for (const Check& c : checks) {
    char value[64];
    std::snprintf(value, sizeof value, "%.3g", c.worst);
    benchmark::AddCustomContext(std::string("check: ") + c.name + " [" + c.unit + "]", value);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv))
    return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
