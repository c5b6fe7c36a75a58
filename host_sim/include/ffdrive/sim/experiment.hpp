#pragma once
// One run of the paper's experiment (§4): the firmware's controller against the Simbody plant
// in lockstep, in-process — hold at the first point, run the joint queue, hold 2.5 s after the
// stop — logged one row per tick.

#include <string>
#include <vector>

#include "ffdrive/control/config.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "ffdrive/sim/log.hpp"
#include "ffdrive/sim/plant.hpp"

namespace ffdrive::sim {

enum class Scalar : std::uint8_t { kDouble, kFloat };

struct ExperimentConfig {
  control::Method method = control::Method::kComplete;
  Scalar scalar = Scalar::kFloat;  // the M4F firmware's variant by default
  PlantConfig plant;
  // The controller's dynamics model (nominal, or identified standard parameters).
  robot::Description controller_description = robot::nominal();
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
