// The controller tick against the in-process rigid plant (perfect model), and its commands.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/hal/inproc.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/sim/rigid_plant.hpp"

using namespace ffdrive;
using control::Method;
using control::Refusal;
using control::State;

namespace {

constexpr double kPi = 3.14159265358979323846;

// A pose away from singularities, arm forward and bent (inside Table 1).
JointVec<double> test_pose() {
  JointVec<double> q;
  q << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  return q;
}

struct Loop {
  const robot::Description& desc = robot::nominal();
  robot::RneaModel<double> model = robot::make_rnea_model<double>(desc);
  control::Controller<double> ctrl;
  sim::RigidPlant plant{desc};
  hal::InProcessHal hal;
  std::uint32_t tick = 0;

  explicit Loop(Method m)
      : ctrl(control::make_config<double>(desc, control::place_gains<double>(desc, test_pose()), m),
             model) {}

  // One lockstep tick: encoders in, controller, torque to the plant, plant advances 1 ms.
  const control::ControllerStatus<double>& step() {
    control::TickInput in;
    in.tick = tick++;
    in.encoder_raw = plant.encoder_raw();
    hal.cycles += 100;
    const auto& out = ctrl.tick(in, hal);
    JointVec<double> tau;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      tau(static_cast<Eigen::Index>(j)) = out.motor_torque_Nm[j] * desc.drives[j].gear_ratio;
    }
    plant.advance(tau);
    return ctrl.status();
  }
  void run(int ticks) {
    for (int i = 0; i < ticks; ++i)
      step();
  }
};

double counts_per_rad(const robot::Drive& d) {
  return d.gear_ratio * d.encoder_counts_per_rev / (2.0 * kPi);
}

}  // namespace

TEST(Controller, BootsToDisabledOnFirstValidEncoderRead) {
  Loop l(Method::kGravity);
  EXPECT_EQ(l.ctrl.state(), State::kBoot);
  l.plant.reset(test_pose());
  l.step();
  EXPECT_EQ(l.ctrl.state(), State::kDisabled);
  EXPECT_FALSE(l.ctrl.tick(control::TickInput{}, l.hal).power_stage_on);
}

// Holding a pose against gravity: gravity and complete hold within one encoder count; pd sags
// by G/Kp per joint.
class Hold : public ::testing::TestWithParam<Method> {};

TEST_P(Hold, SteadyStateAgainstGravity) {
  Loop l(GetParam());
  l.plant.reset(test_pose());
  l.step();
  ASSERT_EQ(l.ctrl.enable(), Refusal::kNone);
  l.run(3000);
  const auto& st = l.ctrl.status();
  ASSERT_EQ(st.state, State::kHolding);
  robot::RneaData<double> data;
  const JointVec<double> g = robot::gravity(l.model, data, l.plant.q());
  for (Eigen::Index j = 0; j < 6; ++j) {
    const double err = test_pose()(j) - l.plant.q()(j);
    const double count = 1.0 / counts_per_rad(l.desc.drives[static_cast<std::size_t>(j)]);
    if (GetParam() == Method::kPd) {
      // At rest Kp·e = G(q): the sag predicted from the gains and the gravity torque.
      const double predicted = g(j) / l.ctrl.config().gains.kp_Nm_per_rad(j);
      EXPECT_NEAR(err, predicted, std::abs(predicted) * 0.02 + 2.0 * count) << "joint " << j;
    } else {
      EXPECT_LE(std::abs(err), count) << "joint " << j;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Methods, Hold,
                         ::testing::Values(Method::kPd, Method::kGravity, Method::kComplete));
