// The PD gain bounds (control::gain_bounds, docs/architecture.md "Gain bounds") on the Simbody
// plant: elastic gears, motor-side friction, 2 kHz current loops, the compliant base, the
// 3 kg payload, its parameters perturbed (seed 1). The firmware's controller (double, gravity
// compensation) holds the arm, a 0.02 rad move of every joint in 0.1 s shakes it, then it holds
// again for 1.2 s. Stable = no growing oscillation: on every joint, the peak deviation from its
// mean over the last 0.4 s (motor encoder and link truth) smaller than over the 0.4 s before
// (growth < 1); no fault. The largest accepted gains — every joint at its Kp and Kd maxima at
// once, and at its Kp maximum with the least damping accepted (Kd = Kp T) — must be stable at
// three poses; gains beyond the bounds show what the bounds keep away (printed, and the
// derivative's growth at twice its bound asserted).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <vector>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/hal/inproc.hpp"
#include "ffdrive/params/param_file.hpp"
#include "ffdrive/sim/plant.hpp"
#include "ffdrive/traj/angle_q28.hpp"

using namespace ffdrive;
using control::Refusal;

namespace {

struct HoldResult {
  bool ok = false;         // enabled, gains accepted, moved, no fault
  JointVec<double> early;  // peak |x - mean| over [0.4, 0.8) s after the move, rad
  JointVec<double> late;   // over [0.8, 1.2) s
  double growth = 0.0;     // the largest late / early over the joints
  double worst_late = 0.0;
  std::uint32_t faults = 0;
};

// Peak deviation from the mean of each joint over rows [a, b).
JointVec<double> peak_deviation(const std::vector<JointVec<double>>& x, std::size_t a,
                                std::size_t b) {
  JointVec<double> mean = JointVec<double>::Zero();
  for (std::size_t k = a; k < b; ++k)
    mean += x[k];
  mean /= static_cast<double>(b - a);
  JointVec<double> peak = JointVec<double>::Zero();
  for (std::size_t k = a; k < b; ++k)
    peak = peak.cwiseMax((x[k] - mean).cwiseAbs());
  return peak;
}

// `bounds_override`: the controller's bounds replaced (to run gains beyond them).
HoldResult hold(const JointVec<double>& q0, const control::Gains<double>& gains,
                const control::GainBounds<double>* bounds_override = nullptr) {
  const robot::Description& desc = robot::nominal();
  auto cfg = control::make_config<double>(desc, control::place_gains<double>(desc, q0),
                                          control::Method::kGravity);
  if (bounds_override != nullptr)
    cfg.gain_bounds = *bounds_override;
  control::Controller<double> ctrl(cfg, robot::make_rnea_model<double>(desc));
  sim::PlantConfig pc;
  pc.seed = 1;
  sim::Plant plant(pc);
  plant.reset(q0);
  hal::InProcessHal hal;
  std::uint32_t tick = 0;
  std::vector<JointVec<double>> motor, link;
  auto step = [&]() {
    control::TickInput in;
    in.tick = tick++;
    in.encoder_raw = plant.sensors().encoder_raw;
    hal.cycles += 1000;
    const auto& out = ctrl.tick(in, hal);
    JointVec<double> m;
    for (std::size_t j = 0; j < kNumJoints; ++j)
      m(static_cast<Eigen::Index>(j)) = out.motor_torque_Nm[j];
    // Until the first enable the brakes hold the arm (the plant keeps its reset holding
    // torque), as in the experiment.
    if (out.power_stage_on)
      plant.set_motor_torque_command(m);
    plant.advance_1ms();
    motor.push_back(ctrl.status().q_rad);
    link.push_back(plant.sensors().q_link_true_rad);
  };
  HoldResult r;
  step();
  if (ctrl.enable() != Refusal::kNone || ctrl.set_gains(gains) != Refusal::kNone)
    return r;
  for (int i = 0; i < 100; ++i)
    step();
  // A 0.02 rad quintic move of every joint in 100 ticks from where the arm is held.
  const JointVec<double> start = ctrl.status().q_ref_rad;
  std::vector<traj::QueuedPoint> pts(101);
  for (std::size_t k = 0; k < pts.size(); ++k) {
    const double s = static_cast<double>(k) / 100.0;
    const double p = s * s * s * (10.0 + s * (-15.0 + 6.0 * s));
    traj::rad_to_q28(JointVec<double>(start + JointVec<double>::Constant(0.02 * p)), pts[k].q_q28);
    pts[k].last = k + 1 == pts.size();
  }
  std::size_t next = 0;
  auto feed = [&]() {
    while (next < pts.size() && ctrl.queue().push(pts[next]) == traj::RingStatus::kOk)
      ++next;
  };
  feed();
  if (ctrl.start() != Refusal::kNone)
    return r;
  while (ctrl.state() == control::State::kTracking) {
    step();
    feed();
  }
  const std::size_t t0 = motor.size();
  for (int i = 0; i < 1200; ++i)
    step();
  r.faults = ctrl.status().fault_history;
  r.ok = ctrl.state() == control::State::kHolding && r.faults == 0u;
  const JointVec<double> em = peak_deviation(motor, t0 + 400, t0 + 800);
  const JointVec<double> lm = peak_deviation(motor, t0 + 800, t0 + 1200);
  const JointVec<double> el = peak_deviation(link, t0 + 400, t0 + 800);
  const JointVec<double> ll = peak_deviation(link, t0 + 800, t0 + 1200);
  r.early = em.cwiseMax(el);
  r.late = lm.cwiseMax(ll);
  for (Eigen::Index j = 0; j < 6; ++j) {
    // A joint at rest to the encoder's resolution has nothing to grow.
    const double e = std::max(r.early(j), 1e-6);
    r.growth = std::max(r.growth, r.late(j) / e);
  }
  r.worst_late = r.late.maxCoeff();
  return r;
}

JointVec<double> pose(std::size_t check_pose) {
  JointVec<double> q;
  for (std::size_t j = 0; j < kNumJoints; ++j)
    q(static_cast<Eigen::Index>(j)) = params::kCheckPoses_rad[check_pose][j];
  return q;
}

JointVec<double> heavy_pose() {  // the unit tests' pose: the largest M22 of those used (2.05)
  JointVec<double> q;
  q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  return q;
}

JointVec<double> light_pose() {  // the planner's seed: elbow folded, the smallest M11 (0.48)
  JointVec<double> q;
  q << 0.0, 0.0, 2.356194490192345, 0.0, 1.5707963267948966, 0.0;
  return q;
}

void print(const char* what, const HoldResult& r) {
  std::printf("%-34s ok %d growth %.3f late peak %.3g rad (", what, r.ok ? 1 : 0, r.growth,
              r.worst_late);
  for (Eigen::Index j = 0; j < 6; ++j)
    std::printf("%s%.2g", j == 0 ? "" : " ", r.late(j));
  std::printf(")\n");
}

}  // namespace

TEST(GainBounds, TheLargestAcceptedGainsHoldTheArmStable) {
  const auto b = control::gain_bounds<double>(robot::nominal());
  control::Gains<double> top;
  top.kp_Nm_per_rad = b.kp_max_Nm_per_rad;
  top.kd_Nms_per_rad = b.kd_max_Nms_per_rad;
  std::printf("bounds: Kp max");
  for (Eigen::Index j = 0; j < 6; ++j)
    std::printf(" %.4g", b.kp_max_Nm_per_rad(j));
  std::printf(", Kd max");
  for (Eigen::Index j = 0; j < 6; ++j)
    std::printf(" %.4g", b.kd_max_Nms_per_rad(j));
  std::printf(", Kp min");
  for (Eigen::Index j = 0; j < 6; ++j)
    std::printf(" %.3g", b.kp_min_Nm_per_rad(j));
  std::printf("\n");
  // The other corner at the largest Kp: the least damping it is accepted with, Kd = Kp T.
  control::Gains<double> least_damped = top;
  least_damped.kd_Nms_per_rad = top.kp_Nm_per_rad * b.kd_per_kp_min_s;
  for (const auto& [name, q] : {std::pair{"p3", pose(1)}, std::pair{"heavy", heavy_pose()},
                                std::pair{"light", light_pose()}}) {
    const HoldResult placed = hold(q, control::place_gains<double>(robot::nominal(), q));
    print((std::string(name) + ", placed gains").c_str(), placed);
    EXPECT_TRUE(placed.ok) << name;
    for (const auto& [what, g] :
         {std::pair{"Kp, Kd max", top}, std::pair{"Kp max, Kd = Kp T", least_damped}}) {
      const HoldResult r = hold(q, g);
      print((std::string(name) + ", " + what).c_str(), r);
      EXPECT_TRUE(r.ok) << name << ", " << what << ": faults 0x" << std::hex << r.faults;
      EXPECT_LT(r.growth, 1.0) << name << ", " << what;
      // The least damped corner still rings (ζ about 0.03 on J2), decaying; the top corner is
      // quiet.
      EXPECT_LT(r.worst_late, g.kd_Nms_per_rad == top.kd_Nms_per_rad ? 1e-4 : 0.02)
          << name << ", " << what;
    }
  }
}

// Beyond the bounds (the controller's bounds lifted for the test): the derivative at twice its
// maximum (Kd T / B = 2.4, past the sampled limit) makes the held arm oscillate with a growing
// amplitude or trip a fault — the bound is not arbitrary. The margins in between are printed.
TEST(GainBounds, BeyondTheDerivativeBoundTheHeldArmIsUnstable) {
  const auto b = control::gain_bounds<double>(robot::nominal());
  control::GainBounds<double> lifted = b;
  lifted.kp_max_Nm_per_rad *= 100.0;
  lifted.kd_max_Nms_per_rad *= 100.0;
  for (double f : {1.25, 1.5, 2.0}) {
    control::Gains<double> g = control::place_gains<double>(robot::nominal(), pose(1));
    g.kd_Nms_per_rad = f * b.kd_max_Nms_per_rad;
    const HoldResult r = hold(pose(1), g, &lifted);
    char what[64];
    std::snprintf(what, sizeof what, "p3, Kd %.2fx its bound", f);
    print(what, r);
    if (f == 2.0) {
      EXPECT_TRUE(!r.ok || r.growth > 1.0 || r.worst_late > 1e-3);
    }
  }
  for (double f : {2.0, 4.0}) {
    control::Gains<double> g;
    g.kp_Nm_per_rad = f * b.kp_max_Nm_per_rad;
    g.kd_Nms_per_rad = b.kd_max_Nms_per_rad;
    const HoldResult r = hold(pose(1), g, &lifted);
    char what[64];
    std::snprintf(what, sizeof what, "p3, Kp %.0fx its bound, Kd max", f);
    print(what, r);
  }
}
