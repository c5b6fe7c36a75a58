#pragma once
// The simulated arm (host only): a Simbody model of the 6-DOF robot with elastic joints
// (Spong-style rotor behind a gear spring-damper), motor-side friction, a first-order current
// loop with torque saturation, quantized wrapping motor encoders, a compliant base with a
// 1-axis accelerometer and a 3-axis accelerometer at the tool. docs/plant.md describes the
// model, every assumption and value, and the measured real-time factor.
//
// Usage (one control tick):
//   PlantConfig config;  config.seed = 7;
//   Plant plant(config);
//   plant.reset(q0);                                    // static equilibrium, quiet start
//   plant.set_motor_torque_command(tau_joint / N);      // motor side, held for the tick
//   plant.advance_1ms();
//   const PlantSensors& s = plant.sensors();            // encoders, accelerometers, truth
//
// Simbody stays behind the pimpl: this header needs only Eigen and the robot description.

#include <array>
#include <cstdint>
#include <memory>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::sim {

// How far the plant's "true" parameters are from the nominal description (uniform, seeded).
struct Tolerances {
  double mass_frac = 0.08;           // link masses ×(1 ± 8 %)
  double com_m = 0.004;              // each COM coordinate ± 4 mm
  double inertia_frac = 0.10;        // each link's inertia tensor ×(1 ± 10 %), one factor
  double friction_frac = 0.20;       // Coulomb, viscous, Stribeck each ×(1 ± 20 %)
  double rotor_inertia_frac = 0.05;  // rotor inertia ×(1 ± 5 %)
  double stiffness_frac = 0.10;      // gear stiffness and damping ×(1 ± 10 %)
};

// The robot's mount: a rigid pedestal body on a 6-axis spring-damper (Bushing) to the floor.
struct BaseMount {
  double mass_kg = 8.0;                            // pedestal + J1 housing below the shoulder
  Vec3<double> com_m{0.0, 0.0, 0.08};              // in the base (mounting flange) frame
  Vec3<double> inertia_kgm2{0.05, 0.05, 0.04};     // principal, about the COM
  double stiffness_N_per_m = 2.0e6;                // each translation (≈ 47 Hz with the arm)
  double stiffness_Nm_per_rad = 1.0e5;             // each rotation (rocking ≈ 30 Hz with the arm)
  double damping_Ns_per_m = 700.0;                 // ≈ 5 % of critical
  double damping_Nms_per_rad = 40.0;               // ≈ 4 % of critical in rocking
  Vec3<double> accel_position_m{0.0, 0.12, 0.05};  // 1-axis sensor on the pedestal
  Vec3<double> accel_axis{1.0, 0.0, 0.0};          // its sensing axis (base frame, unit)
};

struct PlantConfig {
  std::uint64_t seed = 1;   // parameter perturbation and sensor noise
  double payload_kg = 3.0;  // true payload at the tool (nominal COM, inertia ∝ mass)
  bool perturb = true;      // false: the true parameters equal the nominal ones
  Tolerances tolerances;
  BaseMount base;
  bool compliant_base = true;  // false: the base is welded to the floor
  bool friction = true;        // motor-side Coulomb + viscous + Stribeck
  bool gear_damping = true;    // the gear spring's damper
  bool base_damping = true;    // the mount's dampers
  bool gravity = true;
  bool sensor_noise = true;
  double tool_accel_noise_m_s2 = 0.05;  // per axis, white, ≈ 5 mg rms at 1 kHz (MEMS class)
  double base_accel_noise_m_s2 = 0.02;
  // Encoder counter value at joint angle 0 (the counter wraps as a uint32, so with 0 it wraps at
  // every zero crossing of a joint: the firmware must unwrap).
  std::array<std::int64_t, kNumJoints> encoder_zero_counts{};
  double integrator_accuracy = 1e-6;  // Simbody RK-Merson relative accuracy
  double max_step_s = 2.5e-4;         // internal step ceiling (≤ 1/20 of the fastest period)
  std::array<bool, kNumJoints> lock_link{};   // tests: hold a link at its reset angle
  std::array<bool, kNumJoints> lock_rotor{};  // tests: hold a rotor at its reset angle
};

struct PlantSensors {
  double time_s = 0.0;
  std::array<std::uint32_t, kNumJoints> encoder_raw{};  // motor side, wrapping counters
  Vec3<double> tool_accel_m_s2 = Vec3<double>::Zero();  // specific force, tool frame, noisy
  double base_accel_m_s2 = 0.0;                         // 1-axis specific force, noisy
  // Truth (for logs and tests; a controller must not use it).
  Vec3<double> tool_gravity_m_s2 = Vec3<double>::Zero();  // gravity vector in the tool frame
  JointVec<double> q_link_true_rad = JointVec<double>::Zero();
  JointVec<double> qd_link_true_rad_s = JointVec<double>::Zero();
  JointVec<double> q_motor_true_rad = JointVec<double>::Zero();  // rotor angle / N (joint units)
  JointVec<double> motor_torque_actual_Nm = JointVec<double>::Zero();  // current loop output
  std::array<bool, kNumJoints> saturated{};  // this tick's command exceeded the peak torque
};

class Plant {
 public:
  explicit Plant(const PlantConfig& config = {},
                 const robot::Description& nominal = robot::nominal());
  ~Plant();
  Plant(const Plant&) = delete;
  Plant& operator=(const Plant&) = delete;

  // Static equilibrium under gravity with the motors (encoders) at q0: the links sag by the
  // gear deflection, the base by its mount deflection, the current loops hold the holding
  // torque and the command is set to it. Time restarts at 0.
  void reset(const JointVec<double>& q0_motor_rad);
  // Motor-side torque command in N·m (= joint torque / N), held until the next call.
  void set_motor_torque_command(const JointVec<double>& motor_torque_Nm);
  // Advances the plant by one control tick (1 ms) with the command held; internal steps as the
  // integrator needs. advance() takes any duration (tests).
  void advance_1ms();
  void advance(double dt_s);
  // Holding brakes on the motor shafts (spring-applied, driven by the drive node): engaged, a
  // rotor is locked where it is; released, it turns free again.
  void set_brakes(const std::array<bool, kNumJoints>& engaged);
  const std::array<bool, kNumJoints>& brakes() const;

  const PlantSensors& sensors() const;
  const robot::Description& true_description() const;  // perturbed, payload included
  const PlantConfig& config() const;

  JointVec<double> holding_motor_torque_Nm() const;  // the last reset's equilibrium torques
  // Ticks (advance calls) in which each joint's command exceeded the peak, since reset.
  const std::array<std::uint64_t, kNumJoints>& saturated_ticks() const;
  std::uint64_t saturated_ticks_any() const;  // ticks with at least one joint saturated
  // Encoder counts per joint revolution (counts per motor rev × gear ratio).
  double counts_per_joint_rev(std::size_t joint) const;
  // Kinetic + potential (gravity, gear springs, mount springs) energy, J (tests).
  double total_energy_J() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Seeded perturbation of a nominal description within the tolerances (used by Plant).
robot::Description perturbed_description(const robot::Description& nominal,
                                         const PlantConfig& config);

}  // namespace ffdrive::sim
