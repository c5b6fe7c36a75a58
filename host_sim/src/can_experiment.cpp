// The experiment in one process over the in-memory CAN bus: the firmware session and the drive
// node exchange the very frames the two programs exchange over vcan (lockstep, deterministic).
#include <memory>

#include "ffdrive/hal/memory_bus.hpp"
#include "ffdrive/sim/can_session.hpp"
#include "ffdrive/sim/plant.hpp"
#include "ffdrive/sim/rigid_plant.hpp"

namespace ffdrive::sim {

namespace {

template <typename S>
void run(const std::vector<JointVec<double>>& q_points, const BusRunConfig& cfg,
         BusRunResult& res) {
  const robot::Description& desc = cfg.description != nullptr ? *cfg.description : robot::nominal();
  auto bus = std::make_unique<hal::MemoryBus>();
  hal::CanPort* fw_port = bus->open();
  hal::CanPort* drive_port = bus->open();

  const PlantConfig& pc = cfg.plant;
  std::unique_ptr<Plant> simbody;
  std::unique_ptr<RigidPlant> rigid;
  std::unique_ptr<DrivePlant> drive_plant;
  if (cfg.rigid_plant) {
    rigid = std::make_unique<RigidPlant>(desc, cfg.rigid_substeps);
    rigid->reset(q_points.front());
    drive_plant = std::make_unique<RigidDrivePlant>(*rigid, desc);
  } else {
    simbody = std::make_unique<Plant>(pc, desc);
    simbody->reset(q_points.front());
    drive_plant = std::make_unique<SimbodyDrivePlant>(*simbody);
  }
  DriveNodeConfig dc = cfg.drive;
  if (!dc.tuning.commissioned())
    dc.tuning = commission_drive(desc, q_points.front());  // as the firmware places its gains
  DriveNode drive(*drive_port, *drive_plant, dc);
  SessionConfig sc = cfg.session;
  if (!cfg.rigid_plant)
    sc.encoder_zero_counts = pc.encoder_zero_counts;
  auto fw = std::make_unique<FirmwareSession<S>>(*fw_port, desc, q_points, sc, q_points.front());
  fw->set_log(cfg.log);
  LockstepCycles cycles;

  drive.service();  // boot-up heartbeats
  fw->drain();
  while (!fw->done()) {
    fw->begin_tick();
    drive.service();
    fw->drain();
    if (!fw->inputs_ready()) {
      res.message = fw->feedback_ready() ? "no torque actual (0x281) from the drive node"
                                         : "no feedback from the drive node in lockstep";
      break;
    }
    cycles.cycles += 1000;
    fw->finish_tick(cycles);
  }
  fw->send_stop();
  drive.service();
  res.session = fw->stats();
  res.drive = drive.stats();
  res.completed = fw->completed();
  if (res.message.empty())
    res.message = fw->failure();
  res.final_state = fw->controller().state();
  res.final_faults = fw->controller().status().faults;
  res.final_fault_history = fw->controller().status().fault_history;
  res.saturated_ticks = fw->controller().status().saturated_ticks;
  res.controller_rows = fw->rows();
  res.plant_rows = drive.rows();
  std::string err;
  if (!merge_rows(res.controller_rows, res.plant_rows, res.log, err)) {
    res.message = err;
    return;
  }
  res.ok = fw->done() && !fw->failed() && drive.stop_requested();
}

}  // namespace

BusRunResult run_over_memory_bus(const std::vector<JointVec<double>>& q_points,
                                 const BusRunConfig& config) {
  BusRunResult res;
  if (q_points.empty()) {
    res.message = "no joint points";
    return res;
  }
  if (config.use_float)
    run<float>(q_points, config, res);
  else
    run<double>(q_points, config, res);
  return res;
}

ExperimentResult run_experiment_over_bus(const std::vector<JointVec<double>>& q_points,
                                         const ExperimentConfig& config) {
  ExperimentResult res;
  if (config.use_model_params) {
    res.message =
        "a lumped whole model (use_model_params) is not supported over the bus: give the arm "
        "parameters (use_arm_params) and the controller's payload";
    return res;
  }
  if (q_points.size() < 2) {
    res.message = "the joint queue needs at least two points";
    return res;
  }
  BusRunConfig b;
  b.session.method = config.method;
  b.session.settle_s = config.settle_s;
  b.session.after_stop_s = config.after_stop_s;
  b.session.payload = config.controller_payload;  // the plant keeps its own (b.plant)
  b.session.use_arm_params = config.use_arm_params;
  b.session.arm_params = config.arm_params;
  b.use_float = config.scalar == Scalar::kFloat;
  b.plant = config.plant;
  b.description = &config.controller_description;
  const BusRunResult r = run_over_memory_bus(q_points, b);
  res.log = r.log;
  res.completed = r.completed;
  res.message = r.ok ? r.message : (r.message.empty() ? "bus run failed" : r.message);
  res.gains = control::place_gains<double>(config.controller_description, q_points.front());
  res.final_status.state = r.final_state;
  res.final_status.method = config.method;
  res.final_status.faults = r.final_faults;
  res.final_status.fault_history = r.final_fault_history;
  res.final_status.saturated_ticks = r.saturated_ticks;
  res.final_status.tick = static_cast<std::uint32_t>(r.log.empty() ? 0 : r.log.size() - 1);
  return res;
}

}  // namespace ffdrive::sim
