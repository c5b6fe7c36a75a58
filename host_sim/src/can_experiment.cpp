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
  const robot::Description& desc = robot::nominal();
  auto bus = std::make_unique<hal::MemoryBus>();
  hal::CanPort* fw_port = bus->open();
  hal::CanPort* drive_port = bus->open();

  PlantConfig pc;
  pc.seed = cfg.seed;
  pc.payload_kg = cfg.payload_kg;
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
  DriveNode drive(*drive_port, *drive_plant, cfg.drive);
  SessionConfig sc = cfg.session;
  if (!cfg.rigid_plant)
    sc.encoder_zero_counts = pc.encoder_zero_counts;
  auto fw = std::make_unique<FirmwareSession<S>>(*fw_port, desc, q_points, sc, q_points.front());
  LockstepCycles cycles;

  drive.service();  // boot-up heartbeats
  fw->drain();
  while (!fw->done()) {
    fw->begin_tick();
    drive.service();
    fw->drain();
    if (!fw->feedback_ready()) {
      res.message = "no feedback from the drive node in lockstep";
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

}  // namespace ffdrive::sim
