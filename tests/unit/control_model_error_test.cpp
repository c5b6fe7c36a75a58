// The closed loop on a plant that is not the controller's model. The plant is independent of
// the firmware's dynamics code: Simbody's rigid chain (sim::RigidModel) gives M(q) and
// C(q, q̇)q̇ + G(q), this file adds the armature N²J_m and the friction law of
// docs/robot-model.md §3 ("Friction"), written out here again, and integrates with RK4 while the
// torque is held for the tick. The controller runs the complete law (paper eq. 16–17) on the
// nominal model (robot::nominal(), the parameters an identification hands over). So a sign
// error in the controller's RNEA or friction is a torque error the plant does not share, and
// the tracking error shows it; the plant's own parameters are the nominal ones or, per seed,
// every link mass and inertia, the payload, the rotor inertias and the friction coefficients
// scaled by a factor drawn in [0.9, 1.1] (the model error an identification leaves, and more).
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <vector>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/hal/inproc.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/sim/rigid_model.hpp"

using namespace ffdrive;
using control::Method;
using control::Refusal;
using control::State;

namespace {

constexpr double kPi = 3.14159265358979323846;

// The arm with every mass, inertia, rotor inertia and friction coefficient scaled by its own
// factor in [1 − share, 1 + share] (seeded); the kinematics and the shape velocities of the
// friction law stay nominal. share = 0: the nominal arm.
robot::Description perturbed_arm(std::uint64_t seed, double share) {
  robot::Description d = robot::nominal();
  std::mt19937_64 gen(seed);
  std::uniform_real_distribution<double> u(1.0 - share, 1.0 + share);
  for (robot::LinkInertial& l : d.links) {
    l.mass_kg *= u(gen);
    l.inertia_com_kgm2 *= u(gen);  // one factor per link: stays positive definite
  }
  d.payload_kg *= u(gen);
  d.payload_inertia_com_kgm2 *= u(gen);
  for (robot::Drive& dr : d.drives) {
    dr.rotor_inertia_kgm2 *= u(gen);
    dr.coulomb_Nm *= u(gen);
    dr.viscous_Nms_per_rad *= u(gen);
    dr.stribeck_Nm *= u(gen);
  }
  return d;
}

// Rigid links by Simbody, armature and friction from the description, RK4 on sub-steps with the
// torque held for the tick; motor-side counters as the drive latches them.
class IndependentPlant {
 public:
  explicit IndependentPlant(const robot::Description& d, int substeps = 2)
      : desc_(d), links_(d), substeps_(substeps) {}

  void reset(const JointVec<double>& q0) {
    q_ = q0;
    qd_.setZero();
  }

  void advance(const JointVec<double>& tau) {
    const double h = kTick_s / substeps_;
    for (int i = 0; i < substeps_; ++i) {
      const JointVec<double> k1v = qd_, k1a = accel(q_, qd_, tau);
      const JointVec<double> k2v = qd_ + 0.5 * h * k1a, k2a = accel(q_ + 0.5 * h * k1v, k2v, tau);
      const JointVec<double> k3v = qd_ + 0.5 * h * k2a, k3a = accel(q_ + 0.5 * h * k2v, k3v, tau);
      const JointVec<double> k4v = qd_ + h * k3a, k4a = accel(q_ + h * k3v, k4v, tau);
      q_ += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
      qd_ += h / 6.0 * (k1a + 2.0 * k2a + 2.0 * k3a + k4a);
    }
  }

  std::array<std::uint32_t, kNumJoints> encoder_raw() const {
    std::array<std::uint32_t, kNumJoints> raw{};
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const robot::Drive& dr = desc_.drives[j];
      const double counts = q_(static_cast<Eigen::Index>(j)) * dr.gear_ratio *
                            dr.encoder_counts_per_rev / (2.0 * kPi);
      raw[j] = static_cast<std::uint32_t>(static_cast<std::int64_t>(std::llround(counts)));
    }
    return raw;
  }

  const JointVec<double>& q() const { return q_; }

 private:
  // docs/robot-model.md §3: F(q̇) = (F_C + F_S v_s² / (q̇² + v_s²)) q̇ / sqrt(q̇² + ε²) + F_V q̇.
  double friction(std::size_t j, double v) const {
    const robot::Drive& dr = desc_.drives[j];
    const double vs2 = dr.stribeck_velocity_rad_s * dr.stribeck_velocity_rad_s;
    const double eps2 = dr.sign_smoothing_rad_s * dr.sign_smoothing_rad_s;
    return (dr.coulomb_Nm + dr.stribeck_Nm * vs2 / (v * v + vs2)) * v / std::sqrt(v * v + eps2) +
           dr.viscous_Nms_per_rad * v;
  }

  JointVec<double> accel(const JointVec<double>& q, const JointVec<double>& qd,
                         const JointVec<double>& tau) {
    JointMat<double> m = links_.mass_matrix(q);
    JointVec<double> rhs = tau - links_.inverse_dynamics(q, qd, JointVec<double>::Zero());
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const auto i = static_cast<Eigen::Index>(j);
      m(i, i) += desc_.drives[j].armature_kgm2();
      rhs(i) -= friction(j, qd(i));
    }
    return m.ldlt().solve(rhs);
  }

  robot::Description desc_;
  sim::RigidModel links_;
  int substeps_;
  JointVec<double> q_ = JointVec<double>::Zero();
  JointVec<double> qd_ = JointVec<double>::Zero();
};

// Arm forward and bent, inside Table 1 (as the controller tests).
JointVec<double> start_pose() {
  JointVec<double> q;
  q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  return q;
}

JointVec<double> move_delta() {
  JointVec<double> d;
  d << 0.4, -0.3, 0.35, 0.5, 0.4, -0.6;
  return d;
}

// Rest-to-rest quintic blend from a to a + delta, `ticks` points.
std::vector<JointVec<double>> quintic(const JointVec<double>& a, const JointVec<double>& delta,
                                      int ticks) {
  std::vector<JointVec<double>> q;
  for (int k = 0; k < ticks; ++k) {
    const double s = static_cast<double>(k) / (ticks - 1);
    q.push_back(JointVec<double>(a + s * s * s * (10.0 - 15.0 * s + 6.0 * s * s) * delta));
  }
  return q;
}

struct MoveSetRun {
  JointVec<double> max_error_rad = JointVec<double>::Zero();  // per joint, while tracking
  std::uint32_t fault_history = 0;
  std::uint32_t saturated_ticks = 0;
  int moves_completed = 0;
};

// The move set: out in 0.6 s (peak 1.9 rad/s on J6), back in 0.4 s (peak 2.8 rad/s on J6,
// 1.9 rad/s on J1), 100 ticks of hold before each.
MoveSetRun run_move_set(const robot::Description& plant_arm, Method method) {
  const robot::Description& arm = robot::nominal();  // what the controller knows
  control::Controller<double> ctrl(
      control::make_config<double>(arm, control::place_gains<double>(arm, start_pose()), method),
      robot::make_rnea_model<double>(arm));
  IndependentPlant plant(plant_arm);
  plant.reset(start_pose());
  hal::InProcessHal hal;
  std::uint32_t tick = 0;
  auto step = [&] {
    control::TickInput in;
    in.tick = tick++;
    in.encoder_raw = plant.encoder_raw();
    const auto& out = ctrl.tick(in, hal);
    JointVec<double> tau = JointVec<double>::Zero();
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      if (out.power_stage_on)
        tau(static_cast<Eigen::Index>(j)) = out.motor_torque_Nm[j] * arm.drives[j].gear_ratio;
    }
    plant.advance(tau);
  };
  MoveSetRun r;
  step();  // boot: the first reading, torque off
  EXPECT_EQ(ctrl.enable(), Refusal::kNone);
  const std::vector<std::vector<JointVec<double>>> moves = {
      quintic(start_pose(), move_delta(), 600),
      quintic(start_pose() + move_delta(), -move_delta(), 400)};
  for (const auto& path : moves) {
    for (int i = 0; i < 100; ++i)
      step();
    std::size_t next = 0;
    auto feed = [&] {
      while (next < path.size()) {
        traj::QueuedPoint p;
        EXPECT_EQ(traj::rad_to_q28(path[next], p.q_q28), traj::AngleStatus::kOk);
        p.last = next + 1 == path.size();
        if (ctrl.queue().push(p) != traj::RingStatus::kOk)
          break;
        ++next;
      }
    };
    feed();
    if (ctrl.start() != Refusal::kNone)
      break;
    while (ctrl.state() == State::kTracking) {
      step();
      feed();
      r.max_error_rad = r.max_error_rad.cwiseMax(ctrl.status().error_rad.cwiseAbs());
    }
    if (ctrl.state() != State::kHolding)
      break;
    ++r.moves_completed;
  }
  r.fault_history = ctrl.status().fault_history;
  r.saturated_ticks = ctrl.status().saturated_ticks;
  return r;
}

void print(const char* what, const MoveSetRun& r) {
  std::printf("%s: max |e| per joint [rad] %.3g %.3g %.3g %.3g %.3g %.3g, faults 0x%x\n", what,
              r.max_error_rad(0), r.max_error_rad(1), r.max_error_rad(2), r.max_error_rad(3),
              r.max_error_rad(4), r.max_error_rad(5), r.fault_history);
}

void expect_within(const MoveSetRun& r, const JointVec<double>& bound, const char* what) {
  EXPECT_EQ(r.moves_completed, 2) << what;
  EXPECT_EQ(r.fault_history, 0u) << what;
  EXPECT_EQ(r.saturated_ticks, 0u) << what << ": the drives never saturate on this move set";
  for (Eigen::Index j = 0; j < 6; ++j)
    EXPECT_LE(r.max_error_rad(j), bound(j)) << what << ", J" << j + 1;
}

}  // namespace

// The plant with the nominal parameters: the controller's model is right, so what is left is
// the sampled loop's own error. Bounds: the measured figure per joint (below) + 50 %.
TEST(ModelError, CompleteOnTheIndependentNominalPlantTracksTheMoveSet) {
  const MoveSetRun r = run_move_set(perturbed_arm(0, 0.0), Method::kComplete);
  print("nominal plant, complete", r);
  JointVec<double> measured;  // max |q* − q| per joint, rounded up
  measured << 8.76e-7, 1.29e-5, 2.33e-5, 6.95e-6, 5.34e-6, 1.57e-6;
  expect_within(r, 1.5 * measured, "nominal plant");
}

// Three seeded plants, each mass, inertia and friction coefficient off by up to ±10 %: the
// nominal model still leaves the error to the PD within the bounds (the largest measured over
// the seeds, per joint, + 25 %).
TEST(ModelError, CompleteOnPlantsTenPercentOffTracksTheMoveSet) {
  JointVec<double> measured;  // max |q* − q| per joint over the three seeds, rounded up
  measured << 2.21e-4, 1.56e-4, 3.26e-4, 9.39e-4, 8.19e-4, 1.58e-3;
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const MoveSetRun r = run_move_set(perturbed_arm(seed, 0.10), Method::kComplete);
    char what[64];
    std::snprintf(what, sizeof what, "plant seed %u, complete", static_cast<unsigned>(seed));
    print(what, r);
    expect_within(r, 1.25 * measured, what);
  }
}
