// The controller's payload as load data (Controller::set_payload): validated, refused while
// tracking or stopping, applied while holding (and disabled, fault) at the next tick boundary by
// rebuilding link 6 of its model in place, without allocation; a controller without load data
// refuses. Against the rigid plant carrying the payload the controller is told, holding is exact.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>
#include <vector>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/hal/inproc.hpp"
#include "ffdrive/robot/payload.hpp"
#include "ffdrive/sim/rigid_plant.hpp"

using namespace ffdrive;
using control::Method;
using control::Refusal;
using control::State;

namespace {

JointVec<double> pose() {
  JointVec<double> q;
  q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  return q;
}

robot::Description with_payload(const robot::Payload& p) {
  robot::Description d = robot::nominal();
  robot::set_payload(d, p);
  return d;
}

robot::StdParams arm() {
  return robot::arm_parameters(robot::nominal());
}

struct Rig {
  const robot::Description& desc = robot::nominal();
  control::Controller<double> ctrl;
  sim::RigidPlant plant;
  hal::InProcessHal hal;
  std::uint32_t tick = 0;

  // The controller with load data (the nominal arm); the rigid plant carries `truth`.
  Rig(const robot::Payload& truth, Method m)
      : ctrl(control::make_config<double>(desc, control::place_gains<double>(desc, pose()), m),
             robot::make_rnea_model<double>(desc, arm()), robot::link_parameters(arm(), 5)),
        plant(with_payload(truth)) {
    plant.reset(pose());
  }

  const control::ControllerStatus<double>& step() {
    control::TickInput in;
    in.tick = tick++;
    in.encoder_raw = plant.encoder_raw();
    hal.cycles += 100;
    const auto& out = ctrl.tick(in, hal);
    JointVec<double> tau;
    for (std::size_t j = 0; j < kNumJoints; ++j)
      tau(static_cast<Eigen::Index>(j)) = out.motor_torque_Nm[j] * desc.drives[j].gear_ratio;
    plant.advance(tau);
    return ctrl.status();
  }
  void run(int n) {
    for (int i = 0; i < n; ++i)
      step();
  }
};

// G(q) of the nominal arm carrying p (what the controller must compute after the change).
JointVec<double> gravity_with(const robot::Payload& p, const JointVec<double>& q) {
  const auto m = robot::make_rnea_model<double>(robot::nominal(), robot::with_payload(arm(), p));
  robot::RneaData<double> d;
  return robot::gravity(m, d, q);
}

std::string fmt(const JointVec<double>& v) {
  std::string s;
  char b[32];
  for (Eigen::Index j = 0; j < v.size(); ++j) {
    std::snprintf(b, sizeof b, " %.2e", v(j));
    s += b;
  }
  return s;
}

std::vector<traj::QueuedPoint> line(const JointVec<double>& a, const JointVec<double>& delta,
                                    int n) {
  std::vector<traj::QueuedPoint> pts;
  for (int k = 0; k < n; ++k) {
    const double s = static_cast<double>(k) / (n - 1);
    const double b = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
    traj::QueuedPoint p;
    EXPECT_EQ(traj::rad_to_q28(JointVec<double>(a + b * delta), p.q_q28), traj::AngleStatus::kOk);
    p.last = k == n - 1;
    pts.push_back(p);
  }
  return pts;
}

}  // namespace

TEST(ControllerPayload, WithoutLoadDataEveryChangeIsRefused) {
  const robot::Description& d = robot::nominal();
  control::Controller<double> ctrl(
      control::make_config<double>(d, control::place_gains<double>(d, pose()), Method::kGravity),
      robot::make_rnea_model<double>(d));
  EXPECT_FALSE(ctrl.has_load_data());
  EXPECT_EQ(ctrl.set_payload(robot::no_payload()), Refusal::kNoLoadData);
  EXPECT_EQ(ctrl.status().last_refusal, Refusal::kNoLoadData);
}

TEST(ControllerPayload, InvalidPayloadsAreRefusedWithTheirCode) {
  Rig r(robot::no_payload(), Method::kGravity);
  r.step();
  ASSERT_EQ(r.ctrl.state(), State::kDisabled);
  const robot::RneaModel<double> before = r.ctrl.model();
  robot::Payload p = robot::payload_of(robot::nominal());
  p.mass_kg = 12.0;
  EXPECT_EQ(r.ctrl.set_payload(p), Refusal::kPayloadMass);
  p = robot::payload_of(robot::nominal());
  p.com_m.z() = 0.31;
  EXPECT_EQ(r.ctrl.set_payload(p), Refusal::kPayloadCom);
  p = robot::payload_of(robot::nominal());
  p.inertia_com_kgm2(0, 0) = -1e-3;
  EXPECT_EQ(r.ctrl.set_payload(p), Refusal::kPayloadInertia);
  p = robot::payload_of(robot::nominal());
  p.inertia_com_kgm2(0, 2) = 1e-3;  // not symmetric
  EXPECT_EQ(r.ctrl.set_payload(p), Refusal::kPayloadInertia);
  p = robot::payload_of(robot::nominal());
  p.inertia_com_kgm2(2, 2) = 0.0070;  // > Ixx + Iyy
  EXPECT_EQ(r.ctrl.set_payload(p), Refusal::kPayloadTriangle);
  p = robot::payload_of(robot::nominal());
  p.mass_kg = 0.0;
  EXPECT_EQ(r.ctrl.set_payload(p), Refusal::kPayloadInertiaWithoutMass);
  p = robot::payload_of(robot::nominal());
  p.com_m.x() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(r.ctrl.set_payload(p), Refusal::kBadArgument);
  EXPECT_EQ(r.ctrl.status().refused_commands, 7u);
  r.step();
  EXPECT_EQ(r.ctrl.status().payload_changes, 0u);
  EXPECT_EQ(r.ctrl.payload().mass_kg, 0.0);
  EXPECT_EQ(r.ctrl.model().mass_kg[5], before.mass_kg[5]);
  EXPECT_EQ(r.ctrl.model().inertia_origin_kgm2[5], before.inertia_origin_kgm2[5]);
}

// The key property: refused while tracking (and stopping), applied while holding, at the next
// tick boundary, and the hold is then exact against a plant carrying that payload.
TEST(ControllerPayload, RefusedWhileTrackingAppliedWhileHolding) {
  const robot::Payload three = robot::payload_of(robot::nominal());
  Rig r(three, Method::kComplete);
  r.step();
  // Told at boot (disabled): in force from the next tick.
  ASSERT_EQ(r.ctrl.set_payload(robot::no_payload()), Refusal::kNone);
  ASSERT_EQ(r.ctrl.enable(), Refusal::kNone);
  r.step();
  EXPECT_EQ(r.ctrl.status().payload_changes, 1u);

  JointVec<double> delta;
  delta << 0.2, -0.1, 0.15, 0.2, 0.2, -0.3;
  const std::vector<traj::QueuedPoint> pts = line(pose(), delta, 400);
  std::size_t next = 0;
  auto fill = [&]() {
    while (next < pts.size() && r.ctrl.queue().push(pts[next]) == traj::RingStatus::kOk)
      ++next;
  };
  // Tracking: refused, nothing changes.
  r.run(5);  // re-settle the hold at the start point before the start check
  fill();
  ASSERT_EQ(r.ctrl.start(), Refusal::kNone);
  for (int i = 0; i < 50; ++i) {
    fill();
    r.step();
  }
  ASSERT_EQ(r.ctrl.state(), State::kTracking);
  EXPECT_EQ(r.ctrl.set_payload(three), Refusal::kWrongState);
  EXPECT_FALSE(r.ctrl.payload_pending());
  // Stopping: refused as well.
  ASSERT_EQ(r.ctrl.stop(), Refusal::kNone);
  ASSERT_EQ(r.ctrl.state(), State::kStopping);
  EXPECT_EQ(r.ctrl.set_payload(three), Refusal::kWrongState);
  int guard = 0;
  while (r.ctrl.state() == State::kStopping && guard++ < 1000)
    r.step();
  ASSERT_EQ(r.ctrl.state(), State::kHolding);
  EXPECT_EQ(r.ctrl.status().payload_changes, 1u);
  EXPECT_EQ(r.ctrl.payload().mass_kg, 0.0);

  // Holding: accepted; it lands at the next tick boundary, not before.
  r.run(3000);
  const JointVec<double> sag = r.ctrl.status().error_rad;  // told 0 kg, carrying 3 kg
  const double m6_before = r.ctrl.model().mass_kg[5];
  ASSERT_EQ(r.ctrl.set_payload(three), Refusal::kNone);
  EXPECT_TRUE(r.ctrl.payload_pending());
  EXPECT_EQ(r.ctrl.model().mass_kg[5], m6_before);
  EXPECT_EQ(r.ctrl.set_payload(three), Refusal::kPayloadPending);
  const auto& st = r.step();
  EXPECT_FALSE(r.ctrl.payload_pending());
  EXPECT_EQ(st.payload_changes, 2u);
  EXPECT_EQ(r.ctrl.payload().mass_kg, 3.0);
  // The rebuilt link 6 is the model built from arm + payload, bit for bit.
  const auto ref =
      robot::make_rnea_model<double>(robot::nominal(), robot::with_payload(arm(), three));
  EXPECT_EQ(r.ctrl.model().mass_kg[5], ref.mass_kg[5]);
  EXPECT_EQ(r.ctrl.model().first_moment_kgm[5], ref.first_moment_kgm[5]);
  EXPECT_EQ(r.ctrl.model().inertia_origin_kgm2[5], ref.inertia_origin_kgm2[5]);
  // This very tick's gravity feedforward is the new model's at the held reference.
  const JointVec<double> g = gravity_with(three, st.q_ref_rad);
  robot::RneaData<double> ws;
  EXPECT_LT((r.ctrl.feedforward_terms(ws).gravity - g).cwiseAbs().maxCoeff(), 1e-9);
  EXPECT_LT((st.torque.feedforward - g).cwiseAbs().maxCoeff(), 1e-9);
  // And the arm, which carries 3 kg, is now held without its sag.
  r.run(3000);
  const JointVec<double> held = r.ctrl.status().error_rad;
  std::printf("hold error per joint (rad), told 0 kg: %s\n           told 3 kg: %s\n",
              fmt(sag).c_str(), fmt(held).c_str());
  // J2-J5 carry the payload's gravity: their sag is gone to under 1 %; J1 (vertical axis) and J6
  // (the payload's COM is on its axis) had none to lose.
  for (Eigen::Index j = 1; j < 5; ++j)
    EXPECT_LT(std::abs(held(j)), 0.01 * std::abs(sag(j))) << "joint " << j + 1;
  EXPECT_LT(held.cwiseAbs().maxCoeff(), 1e-5);
}

TEST(ControllerPayload, DisabledAndFaultAcceptAndNothingAllocates) {
  Rig r(robot::no_payload(), Method::kGravity);
  r.step();
  ASSERT_EQ(r.ctrl.state(), State::kDisabled);
  Eigen::internal::set_is_malloc_allowed(false);
  const Refusal a = r.ctrl.set_payload(robot::scaled_payload(robot::nominal(), 1.0));
  r.step();
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(a, Refusal::kNone);
  EXPECT_EQ(r.ctrl.payload().mass_kg, 1.0);
  // A fault (the drive reports it removed torque while enabled): changes are still accepted.
  ASSERT_EQ(r.ctrl.enable(), Refusal::kNone);
  control::TickInput in;
  in.tick = r.tick++;
  in.encoder_raw = r.plant.encoder_raw();
  in.drive_fault = true;
  r.ctrl.tick(in, r.hal);
  ASSERT_EQ(r.ctrl.state(), State::kFault);
  EXPECT_EQ(r.ctrl.set_payload(robot::no_payload()), Refusal::kNone);
  r.step();
  EXPECT_EQ(r.ctrl.payload().mass_kg, 0.0);
  EXPECT_EQ(r.ctrl.status().payload_changes, 2u);
}
