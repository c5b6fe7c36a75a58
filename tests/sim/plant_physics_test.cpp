// The plant's physics: equilibrium after reset, elastic-joint frequency, energy conservation,
// current-loop lag, saturation count, encoder wrap, determinism, real-time factor.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <iostream>

#include "ffdrive/sim/plant.hpp"

namespace ffdrive::sim {
namespace {

constexpr double kTwoPi = 6.283185307179586;

JointVec<double> test_pose() {
  JointVec<double> q;
  q << 0.4, 0.3, 2.2, 0.3, 0.6, 0.2;  // a working pose inside Table 1, elbow bent forward
  return q;
}

std::int64_t diff_counts(std::uint32_t a, std::uint32_t b) {
  return static_cast<std::int32_t>(a - b);  // modulo 2^32, as the firmware unwraps
}

TEST(PlantPhysics, HoldsStillAfterResetWithinOneCountForOneSecond) {
  Plant plant(PlantConfig{});  // perturbed, 3 kg payload, compliant base, noise
  plant.reset(test_pose());
  const auto raw0 = plant.sensors().encoder_raw;
  const JointVec<double> hold = plant.holding_motor_torque_Nm();
  EXPECT_GT(std::abs(hold(1)), 0.05) << "joint 2 carries the arm's weight";
  std::int64_t worst = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < 1000; ++k) {
    plant.set_motor_torque_command(hold);
    plant.advance_1ms();
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      worst = std::max(worst, std::abs(diff_counts(plant.sensors().encoder_raw[j], raw0[j])));
    }
  }
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LE(worst, 1);
  EXPECT_NEAR(plant.sensors().time_s, 1.0, 1e-9);
  // Real-time factor (plant time / wall time), reported for docs/plant.md; not asserted.
  std::cout << "plant real-time factor (holding, 1 s): " << 1.0 / wall_s << "\n";
  RecordProperty("real_time_factor", std::to_string(1.0 / wall_s));
}

// The holding brakes lock the rotors where they are: with no motor torque the arm stays (the
// links hang on the gear springs, already deflected by the holding load), and released it
// falls — so it was the brakes that held it.
TEST(PlantPhysics, HoldingBrakesLockTheRotorsAndReleaseThem) {
  Plant plant(PlantConfig{});
  plant.reset(test_pose());
  const JointVec<double> motor0 = plant.sensors().q_motor_true_rad;
  const JointVec<double> link0 = plant.sensors().q_link_true_rad;
  std::array<bool, kNumJoints> all{};
  all.fill(true);
  plant.set_brakes(all);
  EXPECT_EQ(plant.brakes(), all);
  plant.set_motor_torque_command(JointVec<double>::Zero());
  for (int k = 0; k < 300; ++k)
    plant.advance_1ms();
  const double rotor_move = (plant.sensors().q_motor_true_rad - motor0).cwiseAbs().maxCoeff();
  const double link_move = (plant.sensors().q_link_true_rad - link0).cwiseAbs().maxCoeff();
  EXPECT_LE(rotor_move, 1e-9) << "a locked rotor does not turn";
  // The current loop's torque decays to zero: the gear carries the load alone, the same load
  // it carried at reset, so the link stays within a small fraction of the deflection.
  EXPECT_LE(link_move, 2e-3);
  plant.set_brakes({});
  EXPECT_EQ(plant.brakes(), (std::array<bool, kNumJoints>{}));
  for (int k = 0; k < 100; ++k)
    plant.advance_1ms();
  EXPECT_GT((plant.sensors().q_motor_true_rad - motor0).cwiseAbs().maxCoeff(), 0.01)
      << "released without torque, the arm falls";
}

TEST(PlantPhysics, AccelerometersAreQuietAfterResetWhenHolding) {
  PlantConfig c;
  c.sensor_noise = false;  // so that any motion shows
  Plant plant(c);
  plant.reset(test_pose());
  const Vec3<double> tool0 = plant.sensors().tool_accel_m_s2;
  const double base0 = plant.sensors().base_accel_m_s2;
  EXPECT_NEAR(tool0.norm(), 9.81, 1e-3);  // at rest the sensor reads 1 g of specific force
  double worst_tool = 0.0;
  double worst_base = 0.0;
  for (int k = 0; k < 300; ++k) {
    plant.set_motor_torque_command(plant.holding_motor_torque_Nm());
    plant.advance_1ms();
    worst_tool = std::max(worst_tool, (plant.sensors().tool_accel_m_s2 - tool0).norm());
    worst_base = std::max(worst_base, std::abs(plant.sensors().base_accel_m_s2 - base0));
  }
  EXPECT_LT(worst_tool, 1e-3);  // m/s², vs 0.05 m/s² sensor noise
  EXPECT_LT(worst_base, 1e-3);
}

TEST(PlantPhysics, RotorOscillatesAtSqrtKOverJ) {
  PlantConfig c;
  c.compliant_base = false;
  c.lock_link.fill(true);  // only the rotors move: each one is a rotor on a gear spring
  c.friction = false;
  c.gear_damping = false;
  c.sensor_noise = false;
  Plant plant(c);
  plant.reset(test_pose());
  JointVec<double> step = JointVec<double>::Constant(0.02);  // motor side, N·m
  const auto& truth = plant.true_description();
  // Deflection offset of the step response: N·tau/k.
  JointVec<double> offset;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto& d = truth.drives[j];
    offset(static_cast<Eigen::Index>(j)) = d.gear_ratio * 0.02 / d.gear_stiffness_Nm_per_rad;
  }
  plant.set_motor_torque_command(step);
  std::array<std::vector<double>, kNumJoints> crossings;
  JointVec<double> prev = JointVec<double>::Zero();
  double t_prev = 0.0;
  for (int k = 0; k < 400; ++k) {
    plant.advance_1ms();
    const auto& s = plant.sensors();
    const JointVec<double> x = s.q_motor_true_rad - test_pose() - offset;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      const auto i = static_cast<Eigen::Index>(j);
      if (k > 0 && prev(i) < 0.0 && x(i) >= 0.0) {  // upward zero crossing, interpolated
        crossings[j].push_back(t_prev + (s.time_s - t_prev) * (-prev(i)) / (x(i) - prev(i)));
      }
    }
    prev = x;
    t_prev = s.time_s;
  }
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const auto& d = truth.drives[j];
    const double expected_Hz = std::sqrt(d.gear_stiffness_Nm_per_rad / d.armature_kgm2()) / kTwoPi;
    ASSERT_GE(crossings[j].size(), 4U) << "joint " << j + 1;
    const double period =
        (crossings[j].back() - crossings[j].front()) / static_cast<double>(crossings[j].size() - 1);
    EXPECT_NEAR(1.0 / period, expected_Hz, 0.02 * expected_Hz) << "joint " << j + 1;
  }
}

TEST(PlantPhysics, WristRollRotorAndLinkOscillateAsATwoMassSpring) {
  // Links 1-5 held, J6's rotor and link free: the deflection θ − q oscillates at
  // sqrt(k (1/J_rotor + 1/J_link)), J_link the link-6 + payload inertia about its axis.
  PlantConfig c;
  c.perturb = false;
  c.compliant_base = false;
  c.friction = false;
  c.gear_damping = false;
  c.sensor_noise = false;
  c.lock_link = {true, true, true, true, true, false};
  Plant plant(c);
  plant.reset(test_pose());
  const auto& truth = plant.true_description();
  const robot::LinkInertial l6 = robot::link6_with_payload(truth);
  const double j_link = l6.inertia_com_kgm2(2, 2) +
                        l6.mass_kg * (l6.com_m.x() * l6.com_m.x() + l6.com_m.y() * l6.com_m.y());
  const auto& d = truth.drives[5];
  const double expected_Hz =
      std::sqrt(d.gear_stiffness_Nm_per_rad * (1.0 / d.armature_kgm2() + 1.0 / j_link)) / kTwoPi;
  JointVec<double> cmd = JointVec<double>::Zero();
  cmd(5) = 0.02;  // motor side: the pair accelerates together and the gear rings
  plant.set_motor_torque_command(cmd);
  std::vector<double> crossings;
  double prev = 0.0;
  double t_prev = 0.0;
  // Mean deflection under the step: the gear carries the link's share of the torque.
  const double mean_defl =
      d.gear_ratio * 0.02 * j_link / (j_link + d.armature_kgm2()) / d.gear_stiffness_Nm_per_rad;
  for (int k = 0; k < 200; ++k) {
    plant.advance_1ms();
    const auto& s = plant.sensors();
    const double x = s.q_motor_true_rad(5) - s.q_link_true_rad(5) - mean_defl;
    if (k > 0 && prev < 0.0 && x >= 0.0) {
      crossings.push_back(t_prev + (s.time_s - t_prev) * (-prev) / (x - prev));
    }
    prev = x;
    t_prev = s.time_s;
  }
  ASSERT_GE(crossings.size(), 4U);
  const double period =
      (crossings.back() - crossings.front()) / static_cast<double>(crossings.size() - 1);
  std::cout << "J6 two-mass: measured " << 1.0 / period << " Hz, expected " << expected_Hz
            << " Hz\n";
  EXPECT_NEAR(1.0 / period, expected_Hz, 0.02 * expected_Hz);
}

TEST(PlantPhysics, ConservesEnergyWithoutFrictionAndDamping) {
  PlantConfig c;
  c.friction = false;
  c.gear_damping = false;
  c.base_damping = false;
  c.sensor_noise = false;
  Plant plant(c);
  plant.reset(test_pose());
  plant.set_motor_torque_command(JointVec<double>::Zero());  // let the arm fall and swing
  plant.advance(0.003);  // the current loop has decayed to e^-38 of the holding torque
  const double e0 = plant.total_energy_J();
  double worst = 0.0;
  double max_speed = 0.0;
  for (int k = 0; k < 300; ++k) {
    plant.advance_1ms();
    worst = std::max(worst, std::abs(plant.total_energy_J() - e0));
    max_speed = std::max(max_speed, plant.sensors().qd_link_true_rad_s.cwiseAbs().maxCoeff());
  }
  std::cout << "energy drift " << worst << " J over 0.3 s, max joint speed " << max_speed
            << " rad/s\n";
  EXPECT_GT(max_speed, 1.0) << "the arm must really move for the test to mean something";
  EXPECT_LT(worst, 1e-6);  // J, while the falling arm's joints reach several rad/s
}

TEST(PlantPhysics, CurrentLoopIsAFirstOrderLagWithTheConfiguredTimeConstant) {
  Plant plant(PlantConfig{});
  plant.reset(test_pose());
  const auto& d = plant.true_description().drives[0];
  const double tc = 1.0 / (kTwoPi * d.current_loop_bandwidth_Hz);
  const JointVec<double> hold = plant.holding_motor_torque_Nm();
  JointVec<double> cmd = hold;
  cmd(0) += 0.3;
  plant.set_motor_torque_command(cmd);
  plant.advance(tc);
  EXPECT_NEAR(plant.sensors().motor_torque_actual_Nm(0) - hold(0), 0.3 * (1.0 - std::exp(-1.0)),
              1e-9);
  plant.advance(2.0 * tc);
  EXPECT_NEAR(plant.sensors().motor_torque_actual_Nm(0) - hold(0), 0.3 * (1.0 - std::exp(-3.0)),
              1e-9);
  EXPECT_NEAR(plant.sensors().motor_torque_actual_Nm(1), hold(1), 1e-12);  // others unchanged
}

TEST(PlantPhysics, SaturationAtPeakTorqueIsCounted) {
  Plant plant(PlantConfig{});
  plant.reset(test_pose());
  const double peak = plant.true_description().drives[1].motor_peak_torque_Nm;
  JointVec<double> cmd = plant.holding_motor_torque_Nm();
  cmd(1) = 2.0 * peak;
  for (int k = 0; k < 10; ++k) {
    plant.set_motor_torque_command(cmd);
    plant.advance_1ms();
    EXPECT_TRUE(plant.sensors().saturated[1]);
    EXPECT_FALSE(plant.sensors().saturated[0]);
  }
  EXPECT_EQ(plant.saturated_ticks()[1], 10U);
  EXPECT_EQ(plant.saturated_ticks()[0], 0U);
  EXPECT_EQ(plant.saturated_ticks_any(), 10U);
  EXPECT_NEAR(plant.sensors().motor_torque_actual_Nm(1), peak, 1e-4 * peak);
  plant.set_motor_torque_command(plant.holding_motor_torque_Nm());
  plant.advance_1ms();
  EXPECT_FALSE(plant.sensors().saturated[1]);
  EXPECT_EQ(plant.saturated_ticks_any(), 10U);
}

TEST(PlantPhysics, EncoderCounterWrapsWithoutAJumpInTheUnwrappedAngle) {
  PlantConfig c;
  c.sensor_noise = false;
  Plant plant(c);
  JointVec<double> q0 = test_pose();
  q0(5) = -0.002;  // joint 6 just below zero: its counter reads near 2^32
  plant.reset(q0);
  const double counts_per_rad = plant.counts_per_joint_rev(5) / kTwoPi;
  std::uint32_t last = plant.sensors().encoder_raw[5];
  EXPECT_GT(last, 0x80000000U);
  std::int64_t unwrapped = static_cast<std::int32_t>(last);  // absolute at boot, as firmware
  JointVec<double> cmd = plant.holding_motor_torque_Nm();
  cmd(5) += 0.05;  // turn joint 6 through zero
  bool wrapped = false;
  for (int k = 0; k < 40; ++k) {
    plant.set_motor_torque_command(cmd);
    plant.advance_1ms();
    const std::uint32_t raw = plant.sensors().encoder_raw[5];
    const std::int64_t step = diff_counts(raw, last);
    EXPECT_LT(std::abs(step), 1 << 20) << "tick " << k;  // a step, never a 2^32 jump
    wrapped = wrapped || (last > 0x80000000U && raw < 0x80000000U);
    unwrapped += step;
    last = raw;
    const double truth_counts = std::floor(plant.sensors().q_motor_true_rad(5) * counts_per_rad);
    EXPECT_EQ(static_cast<double>(unwrapped), truth_counts) << "tick " << k;
  }
  EXPECT_TRUE(wrapped);
  EXPECT_GT(plant.sensors().q_motor_true_rad(5), 0.002);
}

TEST(PlantPhysics, SameSeedGivesBitIdenticalRuns) {
  auto run = [](std::uint64_t seed) {
    PlantConfig c;
    c.seed = seed;
    Plant plant(c);
    plant.reset(test_pose());
    std::vector<double> out;
    JointVec<double> cmd = plant.holding_motor_torque_Nm();
    for (int k = 0; k < 200; ++k) {
      cmd(0) = plant.holding_motor_torque_Nm()(0) + 0.2 * std::sin(0.05 * k);
      plant.set_motor_torque_command(cmd);
      plant.advance_1ms();
      const auto& s = plant.sensors();
      out.push_back(s.tool_accel_m_s2(0));
      out.push_back(s.base_accel_m_s2);
      out.push_back(s.q_link_true_rad(0));
      out.push_back(static_cast<double>(s.encoder_raw[0]));
    }
    return std::make_pair(out, plant.true_description().links[1].mass_kg);
  };
  const auto a = run(11);
  const auto b = run(11);
  const auto c = run(12);
  EXPECT_EQ(a.first, b.first);  // bitwise equal doubles
  EXPECT_EQ(a.second, b.second);
  EXPECT_NE(a.second, c.second);  // another seed, another plant
}

TEST(PlantPhysics, PerturbationStaysWithinTheStatedTolerances) {
  const auto& nom = robot::nominal();
  for (std::uint64_t seed = 1; seed <= 20; ++seed) {
    PlantConfig c;
    c.seed = seed;
    const robot::Description t = perturbed_description(nom, c);
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      EXPECT_LE(std::abs(t.links[j].mass_kg / nom.links[j].mass_kg - 1.0),
                c.tolerances.mass_frac + 1e-12);
      EXPECT_LE((t.links[j].com_m - nom.links[j].com_m).cwiseAbs().maxCoeff(),
                c.tolerances.com_m + 1e-12);
      EXPECT_LE(std::abs(t.drives[j].coulomb_Nm / nom.drives[j].coulomb_Nm - 1.0),
                c.tolerances.friction_frac + 1e-12);
    }
    EXPECT_EQ(t.payload_kg, 3.0);
  }
  PlantConfig exact;
  exact.perturb = false;
  EXPECT_EQ(perturbed_description(nom, exact).links[2].mass_kg, nom.links[2].mass_kg);
}

}  // namespace
}  // namespace ffdrive::sim
