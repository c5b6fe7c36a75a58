// ffdrive-plant: the Simbody arm as the six-axis CiA 402 drive (node 1) on a CAN interface
// (docs/hil.md, docs/protocol.md). Placed at the first point of the planned path, it answers
// each SYNC with the encoder feedback and applies each command's torque (target + offset);
// its time is the SYNC count. Ends on NMT stop and writes its half of the per-tick rows.
#include <errno.h>
#include <poll.h>
#include <time.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "ffdrive/hal/socketcan.hpp"
#include "ffdrive/sim/can_lockstep.hpp"
#include "ffdrive/sim/can_nodes.hpp"
#include "ffdrive/sim/can_setup.hpp"
#include "ffdrive/sim/cli.hpp"
#include "ffdrive/sim/fault_bus.hpp"
#include "ffdrive/sim/ident_io.hpp"
#include "ffdrive/sim/plant.hpp"
#include "ffdrive/sim/rigid_plant.hpp"

using namespace ffdrive;
namespace cli = ffdrive::sim::cli;

namespace {

const char* const kProgram = "ffdrive-plant";

int fail(const std::string& msg) {
  return cli::fail(kProgram, msg);
}

struct Options {
  std::string can_if, points_file, path_list, excitation_file, out = ".", stuck_encoder;
  std::uint64_t seed = 1;
  double payload_kg = 3.0, idle_timeout_s = 60.0;
  std::uint32_t command_timeout = 10;
  bool rigid = false, torque_actual = false;
  std::size_t stuck_joint = 0, blocked_joint = 0;  // 0: none (joints count from 1)
  std::uint64_t stuck_ms = 0;
};

void add_options(CLI::App& app, Options& o) {
  app.add_option("--can", o.can_if, "the CAN interface (e.g. vcan0)")->type_name("IF")->required();
  app.add_option("--points", o.points_file, "teach points CSV")
      ->type_name("FILE")
      ->default_str("the paper's Table 2");
  app.add_option("--path", o.path_list,
                 "the firmware's path (comma-separated point names): the arm starts at its first "
                 "point")
      ->type_name("LIST")
      ->default_str("p3,p7,p8,p5");
  cli::add_whole(app, "--seed", o.seed, 0, 4'000'000'000ull,
                 "parameter perturbation and sensor noise");
  cli::add_real(app, "--payload-kg", o.payload_kg, 0.0, 10.0, "true payload at the tool, kg", "KG");
  app.add_flag("--rigid", o.rigid, "the rigid forward-dynamics plant instead of Simbody");
  CLI::Option* exc =
      app.add_option("--excitation", o.excitation_file,
                     "an identification run (ffdrive-ident excite): the arm starts at the "
                     "excitation's first point, not the path's")
          ->type_name("FILE")
          ->default_str("none");
  app.add_flag("--torque-actual", o.torque_actual,
               "map TPDO2 0x281: the measured motor torques after each feedback (what "
               "ffdrive-ident run --can logs)");
  app.add_option("--stuck-encoder", o.stuck_encoder,
                 "fault injection: joint J's (1-6) motor encoder repeats its value from the "
                 "plant's millisecond MS on")
      ->type_name("J@MS")
      ->default_str("none")
      ->check(CLI::Validator(
          [&o](std::string& v) -> std::string {
            const auto at = v.find('@');
            std::uint64_t j = 0, ms = 0;
            if (at == std::string::npos || !cli::parse_whole(v.substr(0, at), j) ||
                !cli::parse_whole(v.substr(at + 1), ms) || j < 1 || j > 6 || ms > 1'000'000'000)
              return "must be J@MS (joint 1-6, a whole millisecond up to 1e9), not '" + v + "'";
            o.stuck_joint = j;
            o.stuck_ms = ms;
            return {};
          },
          ""));
  CLI::Option* block = cli::add_whole(app, "--block-joint", o.blocked_joint, 1, 6,
                                      "fault injection: link J is blocked at its start angle "
                                      "(Simbody plant only)",
                                      "J");
  block->default_str("none");
  block->excludes("--rigid");
  cli::add_whole(app, "--command-timeout", o.command_timeout, 1, 1000,
                 "SYNCs without a command before torque off");
  cli::add_real(app, "--idle-timeout-s", o.idle_timeout_s, 0.1, 3600.0,
                "give up after T s of waiting without a frame (exit status 1; a pause of the "
                "whole machine does not count)",
                "T");
  app.add_option("--out", o.out, "folder of plant_rows.txt and plant_report.txt")
      ->type_name("DIR")
      ->default_str(o.out);
  // The arm starts at the excitation's first point: a path would be ignored.
  exc->excludes("--points");
  exc->excludes("--path");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "The Simbody arm as the six-axis CiA 402 drive (node 1) on a CAN interface "
      "(docs/hil.md): answers each SYNC with the encoder feedback, applies each command's "
      "torque, ends on NMT stop and writes its half of the per-tick rows.",
      kProgram};
  Options o;
  add_options(app, o);
  cli::configure(app,
                 "1 no frame for --idle-timeout-s seconds (is ffdrive-fw running?), its "
                 "files are written all the same");
  if (const int rc = cli::parse(app, argc, argv); rc >= 0)
    return rc;

  std::vector<JointVec<double>> q_points;
  std::string err;
  if (!o.excitation_file.empty()) {
    sim::Excitation e;
    if (!sim::read_excitation(o.excitation_file, e, &err))
      return fail(err);
    q_points = e.joint_points();
  } else if (!sim::plan_for_run(o.points_file, o.path_list, q_points, err)) {
    return fail(err);
  }
  // Inputs are read: now the output folder.
  std::error_code ec;
  std::filesystem::create_directories(o.out, ec);
  if (ec)
    return fail("cannot create --out '" + o.out + "': " + ec.message());
  const std::string& can_if = o.can_if;
  const std::string& out = o.out;
  const bool rigid = o.rigid;

  hal::SocketCanPort port(can_if.c_str());
  if (!port.open()) {
    return fail(sim::can_open_error(can_if, port.last_errno()));
  }

  const robot::Description& desc = robot::nominal();
  sim::PlantConfig pc;
  pc.seed = o.seed;
  pc.payload_kg = o.payload_kg;
  if (o.blocked_joint != 0)
    pc.lock_link[o.blocked_joint - 1] = true;
  std::unique_ptr<sim::Plant> simbody;
  std::unique_ptr<sim::RigidPlant> rigid_plant;
  std::unique_ptr<sim::DrivePlant> plant;
  if (rigid) {
    rigid_plant = std::make_unique<sim::RigidPlant>(desc);
    rigid_plant->reset(q_points.front());
    plant = std::make_unique<sim::RigidDrivePlant>(*rigid_plant, desc);
  } else {
    simbody = std::make_unique<sim::Plant>(pc, desc);
    simbody->reset(q_points.front());
    plant = std::make_unique<sim::SimbodyDrivePlant>(*simbody);
  }
  sim::DriveNodeConfig dc;
  dc.command_timeout_syncs = o.command_timeout;
  dc.send_torque_actual = o.torque_actual;
  // Commissioned as the firmware places its gains: at the first point of the run.
  dc.tuning = sim::commission_drive(desc, q_points.front());
  // Fault injection between the arm and its drive (sim/fault_bus.hpp): a stuck encoder. The
  // wrapper's catch-up is not used (the drive sees every SYNC here), so it only passes through.
  sim::FaultyDrivePlant faulty(*plant, dc.command_timeout_syncs);
  if (o.stuck_joint != 0)
    faulty.stick_encoder(o.stuck_joint - 1, o.stuck_ms);
  sim::DriveNode drive(port, faulty, dc);  // sends the boot-up heartbeat
  // The rows of a 30 s run before the first SYNC: the drive's loop never copies its log while
  // the firmware waits for it (longer runs still work, with one reallocation per doubling).
  drive.reserve_rows(30'000);
  std::fprintf(stderr, "ffdrive-plant: node 1 on %s, %s plant at the path's first point\n",
               can_if.c_str(), rigid ? "rigid" : "Simbody");

  // The idle time is waiting summed in steps of at most 0.5 s (sim::PeerTimeout): a pause of
  // the whole machine, both programs stopped, is no silence of the firmware.
  sim::PeerTimeout idle(static_cast<std::uint64_t>(o.idle_timeout_s * 1e9), 500'000'000ull);
  idle.restart(sim::fast_ns());
  double last_hb_s = 0.0;
  bool timed_out = false;
  while (!drive.stop_requested()) {
    pollfd p{port.fd(), POLLIN, 0};
    const int r = port.fd() >= 0 ? poll(&p, 1, 100) : (poll(nullptr, 0, 100), 0);
    const std::uint64_t t_ns = sim::fast_ns();
    const double t = 1e-9 * static_cast<double>(t_ns);
    const bool heard = r > 0 && drive.service() > 0;
    if (heard)
      idle.restart(t_ns);
    if (port.status() != hal::CanStatus::kOk)
      port.service();  // reopen when the interface is back
    // Until the first SYNC, announce the node every 100 ms (the firmware waits for it).
    if (drive.stats().syncs == 0 && t - last_hb_s > 0.1) {
      can::Frame f;
      if (can::encode(can::kDriveNode, can::Heartbeat{can::kHbPreOperational}, f) ==
          can::Reject::kNone)
        port.send(sim::to_hal(f));
      last_hb_s = t;
    }
    if (!heard && idle.expired(t_ns)) {
      timed_out = true;
      break;
    }
  }

  if (!sim::write_rows_exact(out + "/plant_rows.txt", drive.rows(), sim::RowHalf::kPlant))
    return fail("cannot write " + out + "/plant_rows.txt");
  const sim::DriveNodeStats& s = drive.stats();
  std::string report;
  char buf[160];
  auto kv = [&](const char* k, unsigned long long v) {
    std::snprintf(buf, sizeof buf, "%s=%llu\n", k, v);
    report += buf;
  };
  kv("syncs", s.syncs);
  kv("sync_gaps", s.sync_gaps);
  kv("commands", s.commands);
  kv("stale_commands", s.stale_commands);
  kv("held_ticks", s.held_ticks);
  kv("timeouts", s.timeouts);
  kv("commands_lost", s.command_seq.lost);
  kv("rejected", s.rejects.total);
  kv("ignored", s.ignored);
  kv("send_failures", s.send_failures);
  kv("torque_frames", s.torque_frames);
  kv("torque_unencodable", s.torque_unencodable);
  kv("quick_stops", s.quick_stops);
  kv("quick_stop_ticks", s.quick_stop_ticks);
  kv("quick_stop_saturated", s.quick_stop_saturated);
  kv("slew_limited", s.slew_limited);
  kv("brake_engagements", s.brake_engagements);
  kv("port_buffer_full", port.stats().buffer_full);
  kv("port_error_frames", port.stats().error_frames);
  kv("port_network_down", port.stats().network_down);
  kv("port_gone", port.stats().gone);
  kv("port_reopens", port.stats().reopens);
  report += sim::bus_report(s.bus, drive.bus_state(), port.stats());
  kv("drive_fault", drive.fault() ? 1 : 0);
  kv("idle_timeout", timed_out ? 1 : 0);
  std::fputs(report.c_str(), stdout);
  if (!sim::write_text(out + "/plant_report.txt", report))
    return fail("cannot write " + out + "/plant_report.txt");
  if (timed_out) {
    fail("no frame for " + cli::format_real(o.idle_timeout_s) + " s: is ffdrive-fw running?");
    return cli::kExitGoalMissed;
  }
  return cli::kExitOk;
}
