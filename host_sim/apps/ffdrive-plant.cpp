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
#include "ffdrive/sim/fault_bus.hpp"
#include "ffdrive/sim/ident_io.hpp"
#include "ffdrive/sim/plant.hpp"
#include "ffdrive/sim/rigid_plant.hpp"

using namespace ffdrive;

namespace {

void usage(std::FILE* f) {
  std::fprintf(f,
               "usage: ffdrive-plant --can IF [options]\n"
               "  --points FILE          teach points CSV (default: the paper's Table 2)\n"
               "  --path LIST            the firmware's path: the arm starts at its first point\n"
               "                         (default p3,p7,p8,p5)\n"
               "  --seed N               parameter perturbation and sensor noise (default 1)\n"
               "  --payload-kg KG        true payload (default 3)\n"
               "  --rigid                the rigid forward-dynamics plant instead of Simbody\n"
               "  --excitation FILE      an identification run (ffdrive-ident excite): the arm\n"
               "                         starts at the excitation's first point, not the path's\n"
               "  --torque-actual        map TPDO2 0x281: the measured motor torques after each\n"
               "                         feedback (what ffdrive-ident run --can logs)\n"
               "  --stuck-encoder J@MS   fault injection: joint J's (1-6) motor encoder repeats\n"
               "                         its value from the plant's millisecond MS on\n"
               "  --block-joint J        fault injection: link J (1-6) is blocked at its start\n"
               "                         angle (Simbody plant only)\n"
               "  --command-timeout N    SYNCs without a command before torque off (default 10)\n"
               "  --idle-timeout-s T     give up after T s without a frame (default 60)\n"
               "  --out DIR              plant_rows.txt, plant_report.txt (default .)\n");
}

int fail(const std::string& msg) {
  std::fprintf(stderr, "ffdrive-plant: %s\n", msg.c_str());
  return 2;
}

// Without a system call per loop (46 us each inside UML): sim::fast_ns.
double now_s() {
  return 1e-9 * static_cast<double>(sim::fast_ns());
}

}  // namespace

int main(int argc, char** argv) {
  std::string can_if, points_file, path_list, excitation_file, out = ".";
  double seed = 1.0, payload_kg = 3.0, command_timeout = 10.0, idle_timeout_s = 60.0;
  bool rigid = false, torque_actual = false;
  double stuck_joint = 0, stuck_ms = 0, blocked_joint = 0;  // 0: none (joints count from 1)
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* name) -> const char* {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "ffdrive-plant: %s needs a value\n", name);
        std::exit(2);
      }
      return argv[++i];
    };
    auto number = [&](const char* name, double lo, double hi, double& v) {
      const char* s = value(name);
      if (!sim::parse_number(s, v) || v < lo || v > hi) {
        std::fprintf(stderr, "ffdrive-plant: %s must be a number from %g to %g, got '%s'\n", name,
                     lo, hi, s);
        std::exit(2);
      }
    };
    if (a == "--can")
      can_if = value("--can");
    else if (a == "--points")
      points_file = value("--points");
    else if (a == "--path")
      path_list = value("--path");
    else if (a == "--seed")
      number("--seed", 0, 4e9, seed);
    else if (a == "--payload-kg")
      number("--payload-kg", 0, 10, payload_kg);
    else if (a == "--rigid")
      rigid = true;
    else if (a == "--excitation")
      excitation_file = value("--excitation");
    else if (a == "--torque-actual")
      torque_actual = true;
    else if (a == "--stuck-encoder") {
      const std::string v = value("--stuck-encoder");
      const auto at = v.find('@');
      if (at == std::string::npos || !sim::parse_number(v.substr(0, at).c_str(), stuck_joint) ||
          !sim::parse_number(v.substr(at + 1).c_str(), stuck_ms) || stuck_joint < 1 ||
          stuck_joint > 6 || stuck_joint != static_cast<int>(stuck_joint) || stuck_ms < 0 ||
          stuck_ms > 1e9 || stuck_ms != static_cast<long>(stuck_ms))
        return fail("--stuck-encoder must be J@MS (joint 1-6, a whole millisecond), got '" + v +
                    "'");
    } else if (a == "--block-joint") {
      number("--block-joint", 1, 6, blocked_joint);
      if (blocked_joint != static_cast<int>(blocked_joint))
        return fail("--block-joint must be a joint number 1-6");
    } else if (a == "--command-timeout")
      number("--command-timeout", 1, 1000, command_timeout);
    else if (a == "--idle-timeout-s")
      number("--idle-timeout-s", 0.1, 3600, idle_timeout_s);
    else if (a == "--out")
      out = value("--out");
    else if (a == "-h" || a == "--help") {
      usage(stdout);
      return 0;
    } else {
      usage(stderr);
      return fail("unknown option '" + a + "'");
    }
  }
  if (can_if.empty()) {
    usage(stderr);
    return fail("--can IF is required (e.g. --can vcan0)");
  }
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec)
    return fail("cannot create --out '" + out + "': " + ec.message());

  if (blocked_joint != 0 && rigid)
    return fail("--block-joint needs the Simbody plant (not --rigid)");

  std::vector<JointVec<double>> q_points;
  std::string err;
  if (!excitation_file.empty()) {
    if (!points_file.empty() || !path_list.empty())
      return fail("--excitation excludes --points and --path (the arm starts at its first point)");
    sim::Excitation e;
    if (!sim::read_excitation(excitation_file, e, &err))
      return fail(err);
    q_points = e.joint_points();
  } else if (!sim::plan_for_run(points_file, path_list, q_points, err)) {
    return fail(err);
  }

  hal::SocketCanPort port(can_if.c_str());
  if (!port.open()) {
    return fail(sim::can_open_error(can_if, port.last_errno()));
  }

  const robot::Description& desc = robot::nominal();
  sim::PlantConfig pc;
  pc.seed = static_cast<std::uint64_t>(seed);
  pc.payload_kg = payload_kg;
  if (blocked_joint != 0)
    pc.lock_link[static_cast<std::size_t>(blocked_joint) - 1] = true;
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
  dc.command_timeout_syncs = static_cast<std::uint32_t>(command_timeout);
  dc.send_torque_actual = torque_actual;
  // Commissioned as the firmware places its gains: at the first point of the run.
  dc.tuning = sim::commission_drive(desc, q_points.front());
  // Fault injection between the arm and its drive (sim/fault_bus.hpp): a stuck encoder. The
  // wrapper's catch-up is not used (the drive sees every SYNC here), so it only passes through.
  sim::FaultyDrivePlant faulty(*plant, dc.command_timeout_syncs);
  if (stuck_joint != 0)
    faulty.stick_encoder(static_cast<std::size_t>(stuck_joint) - 1,
                         static_cast<std::uint64_t>(stuck_ms));
  sim::DriveNode drive(port, faulty, dc);  // sends the boot-up heartbeat
  // The rows of a 30 s run before the first SYNC: the drive's loop never copies its log while
  // the firmware waits for it (longer runs still work, with one reallocation per doubling).
  drive.reserve_rows(30'000);
  std::fprintf(stderr, "ffdrive-plant: node 1 on %s, %s plant at the path's first point\n",
               can_if.c_str(), rigid ? "rigid" : "Simbody");

  double last_frame_s = now_s(), last_hb_s = 0.0;
  bool timed_out = false;
  while (!drive.stop_requested()) {
    pollfd p{port.fd(), POLLIN, 0};
    const int r = port.fd() >= 0 ? poll(&p, 1, 100) : (poll(nullptr, 0, 100), 0);
    const double t = now_s();
    if (r > 0 && drive.service() > 0)
      last_frame_s = t;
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
    if (t - last_frame_s > idle_timeout_s) {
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
  if (timed_out)
    return fail("no frame for " + std::to_string(idle_timeout_s) + " s: is ffdrive-fw running?");
  return 0;
}
