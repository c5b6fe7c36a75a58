#pragma once
// One run of the paper's experiment (§4): the firmware's controller against the Simbody plant
// in lockstep, in-process — hold at the first point, run the joint queue, hold 2.5 s after the
// stop — logged one row per tick.

#include <string>
#include <vector>

#include "ffdrive/control/config.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/payload.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "ffdrive/sim/log.hpp"
#include "ffdrive/sim/plant.hpp"

namespace ffdrive::sim {

enum class Scalar : std::uint8_t { kDouble, kFloat };

// The nominal payload's shape (robot::scaled_payload) at another mass: what a program builds
// from a --payload-kg style option, for the controller as the plant uses it for its truth.
robot::Payload payload_from_mass(double mass_kg, const robot::Description& d = robot::nominal());

struct ExperimentConfig {
  control::Method method = control::Method::kComplete;
  Scalar scalar = Scalar::kFloat;  // the M4F firmware's variant by default
  // The plant, with its own TRUE payload (plant.payload_kg, the nominal shape at that mass).
  PlantConfig plant;
  // The controller's kinematics, drives and arm (its gains are placed on this description).
  robot::Description controller_description = robot::nominal();
  // The controller's payload (load data): added on link 6 to its arm parameters, told at boot.
  // Separate from the plant's: equal in a normal run, different in a mismatch study.
  robot::Payload controller_payload = robot::payload_of(robot::nominal());
  // The controller's ARM parameters without the payload (params::ParamSet::arm_params(),
  // robot::arm_parameters()); otherwise controller_description's arm.
  bool use_arm_params = false;
  robot::StdParams arm_params = robot::StdParams::Zero();
  // A whole model with a payload lumped in (params::ParamSet::std_params(),
  // robot::standard_parameters()): the controller runs on it as it is, without load data, and
  // controller_payload is NOT applied. Takes precedence over use_arm_params.
  bool use_model_params = false;
  robot::StdParams model_params = robot::StdParams::Zero();
  double settle_s = 0.3;      // hold at the first point before the start
  double after_stop_s = 2.5;  // hold after the last point (the paper measured 2 s)
  bool progress = false;      // a progress line on stderr
};

struct ExperimentResult {
  Log log;
  bool completed = false;                          // the trajectory ran to its end without a fault
  std::string message;                             // why not, when not
  control::ControllerStatus<double> final_status;  // converted to double
  control::Gains<double> gains;
};

// Runs the joint queue `q_points` (one point per 1 ms tick, rad).
ExperimentResult run_experiment(const std::vector<JointVec<double>>& q_points,
                                const ExperimentConfig& config);

}  // namespace ffdrive::sim
