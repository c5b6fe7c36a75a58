// ffdrive-fw: the firmware core built for the host with the SocketCAN HAL (docs/hil.md).
// Plans the gate path (or --path), talks to the six-axis drive (ffdrive-plant) over CAN:
// lockstep (the tick advances when the drive has answered) or real time (1 ms timerfd,
// SCHED_FIFO where allowed, deadline misses counted). Also: the same run in-process over the
// in-memory bus (--inproc), the merge of the two programs' row files (--merge), a candump log
// decoder (--decode) and the bus-load table (--bus-load).
#include <errno.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/timerfd.h>
#include <time.h>
#include <unistd.h>

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "ffdrive/can/budget.hpp"
#include "ffdrive/hal/socketcan.hpp"
#include "ffdrive/sim/can_decode.hpp"
#include "ffdrive/sim/can_lockstep.hpp"
#include "ffdrive/sim/can_session.hpp"
#include "ffdrive/sim/can_setup.hpp"
#include "ffdrive/sim/cli.hpp"
#include "ffdrive/sim/experiment.hpp"
#include "ffdrive/sim/ident_io.hpp"
#include "ffdrive/sim/metrics.hpp"
#include "ffdrive/sim/progress.hpp"

using namespace ffdrive;
namespace cli = ffdrive::sim::cli;

namespace {

const char* const kProgram = "ffdrive-fw";

int fail(const std::string& msg) {
  return cli::fail(kProgram, msg);
}

// Stage timers in real time: nanoseconds (the budget is 500 µs), without a system call
// (sim::fast_ns).
struct NsCycles {
  std::uint32_t cycle_count() { return static_cast<std::uint32_t>(sim::fast_ns()); }
};

struct Options {
  std::string can_if;
  bool inproc = false, realtime = false, commands = false, quiet = false, auto_enable = true;
  std::string merge_dir, decode_file;
  bool bus_load = false;
  std::string mode = "lockstep", method_name = "complete", scalar = "float";
  control::Method method = control::Method::kComplete;
  std::string points_file, path_list;
  bool use_float = true;
  double duration_s = 0.0, settle_s = 0.3, after_stop_s = 2.5;
  double payload_kg = 3.0;  // the controller's load data at boot (--inproc: the plant's too)
  bool payload_given = false;
  std::string params_file;  // identified parameters (.ffp): the controller's arm and payload
  params::ParamSet params;
  std::uint64_t feedback_timeout = 0, deadline_us = 800, seed = 1;
  std::string out = ".";
};

void add_options(CLI::App& app, Options& o) {
  // The five ways to run, one at a time (check_options).
  const std::string modes = "Modes (one of)";
  app.add_option("--can", o.can_if, "run against ffdrive-plant over this SocketCAN interface")
      ->type_name("IF")
      ->group(modes);
  app.add_flag("--inproc", o.inproc,
               "the same run in one process, over the in-memory bus (lockstep)")
      ->group(modes);
  app.add_option("--merge", o.merge_dir,
                 "join DIR/fw_rows.txt and DIR/plant_rows.txt into DIR/log.csv and "
                 "DIR/metrics.json")
      ->type_name("DIR")
      ->group(modes);
  app.add_option("--decode", o.decode_file, "print a candump -l log by frame and field")
      ->type_name("FILE")
      ->group(modes);
  app.add_flag("--bus-load", o.bus_load, "print the protocol's bus-load table (markdown)")
      ->group(modes);
  cli::add_choice(app, "--mode", o.mode, {"lockstep", "realtime"},
                  "lockstep: a tick when the drive has answered; realtime: a 1 ms timerfd, "
                  "SCHED_FIFO where allowed, deadline misses counted",
                  "M");
  cli::add_choice(app, "--method", o.method_name, {"pd", "gravity", "complete"},
                  "the controller's feedforward", "M");
  app.add_option("--points", o.points_file, "teach points CSV")
      ->type_name("FILE")
      ->default_str("the paper's Table 2");
  app.add_option("--path", o.path_list, "comma-separated point names")
      ->type_name("LIST")
      ->default_str("p3,p7,p8,p5");
  cli::add_choice(app, "--scalar", o.scalar, {"float", "double"},
                  "the controller's scalar (float: the M4F variant)", "S");
  app.add_flag("--commands", o.commands,
               "no script: commands from the bus (0x610) move the state machine (enabled once "
               "at boot: the simulated arm has no brake); needs --duration-s; an NMT stop ends "
               "the run");
  app.add_flag_function(
      "--no-auto-enable", [&o](std::int64_t) { o.auto_enable = false; },
      "with --commands: stay disabled until an enable command");
  cli::add_real(app, "--duration-s", o.duration_s, 0.001, 3600.0, "stop after T seconds of ticks",
                "T")
      ->default_str("the script's end");
  cli::add_real(app, "--settle-s", o.settle_s, 0.0, 60.0, "script: hold before the start, s", "T");
  cli::add_real(app, "--after-stop-s", o.after_stop_s, 0.0, 60.0, "script: hold after the end, s",
                "T");
  cli::add_whole(app, "--feedback-timeout", o.feedback_timeout, 1, 1000,
                 "ticks without fresh feedback before the watchdog latches")
      ->default_str("the controller's, 20");
  cli::add_whole(app, "--deadline-us", o.deadline_us, 10, 990,
                 "realtime: wait for the feedback at most U us after SYNC", "U");
  cli::add_real(app, "--payload-kg", o.payload_kg, 0.0, 10.0,
                "the payload the controller is told at boot (load data; a client changes it "
                "with the set-payload command); --inproc: the plant carries it too, over CAN the "
                "drive has its own (ffdrive-plant --payload-kg)",
                "KG");
  app.add_option("--params", o.params_file,
                 "identified parameters (ffdrive-ident's .ffp, format 2): the controller's arm "
                 "and, unless --payload-kg is given, its payload (load data); a refused file "
                 "stops the run")
      ->type_name("FILE")
      ->default_str("the description's CAD parameters");
  cli::add_whole(app, "--seed", o.seed, 0, 4'000'000'000ull, "--inproc: the plant's seed");
  app.add_option("--out", o.out,
                 "results: fw_rows.txt, fw_ticks.txt, fw_report.txt, fw_log.txt (one line per "
                 "fault, torque off, quick stop, bus state); --inproc also plant_rows.txt, "
                 "log.csv, metrics.json")
      ->type_name("DIR")
      ->default_str(o.out);
  app.add_flag("--quiet", o.quiet, "no progress lines");
}

// What the parser cannot check: one mode, and the options each mode needs. -1: go on.
int check_options(const CLI::App& app, Options& o) {
  const int modes = (o.can_if.empty() ? 0 : 1) + (o.inproc ? 1 : 0) +
                    (o.merge_dir.empty() ? 0 : 1) + (o.decode_file.empty() ? 0 : 1) +
                    (o.bus_load ? 1 : 0);
  if (modes == 0)
    return cli::usage_error(app,
                            "give one of --can IF, --inproc, --merge DIR, --decode FILE, "
                            "--bus-load");
  if (modes > 1)
    return cli::usage_error(app,
                            "--can, --inproc, --merge, --decode and --bus-load exclude each "
                            "other");
  if (o.commands && o.duration_s <= 0.0)
    return cli::usage_error(app, "--commands needs --duration-s (the run has no script to end it)");
  o.realtime = o.mode == "realtime";
  if (o.inproc && o.realtime)
    return cli::usage_error(app, "--inproc runs in lockstep only");
  o.use_float = o.scalar == "float";
  sim::parse_method(o.method_name, o.method);
  o.payload_given = app.count("--payload-kg") > 0;
  if (!o.params_file.empty()) {
    // A refused file stops the run: the CAD parameters would silently stand in otherwise.
    std::string err;
    if (!sim::load_param_file(o.params_file, params::identity_of(robot::nominal()), o.params, &err))
      return cli::fail(kProgram, "--params: " + err);
    if (o.params.payload_lumped)
      return cli::fail(kProgram, "--params: " + o.params_file +
                                     " has its payload lumped into the arm (format 1): give a "
                                     "format-2 file with load data");
  }
  return -1;
}

int print_bus_load() {
  struct Row {
    const char* name;
    const can::LoadItem* items;
    std::size_t n;
    bool fd_only;
  };
  const Row rows[] = {
      {"ffdrive mapping (six-axis device, CAN FD)", can::kChosenMapping.data(),
       can::kChosenMapping.size(), true},
      {"the same + torque actual 0x281 (identification runs)", can::kIdentificationMapping.data(),
       can::kIdentificationMapping.size(), true},
      {"six single-axis drives, classic 8-byte PDOs", can::kPerAxisClassic.data(),
       can::kPerAxisClassic.size(), false},
      {"six single-axis drives, CAN FD PDOs", can::kPerAxisFd.data(), can::kPerAxisFd.size(), true},
      {"minimal mapping (4 B positions, 2 B torques), classic", can::kMinimalClassic.data(),
       can::kMinimalClassic.size(), false},
  };
  std::printf("| mapping | frames/s | classic CAN 1 Mbit/s | CAN FD 1/5 Mbit/s |\n");
  std::printf("|---|---|---|---|\n");
  for (const Row& r : rows) {
    double fps = 0.0;
    for (std::size_t i = 0; i < r.n; ++i)
      fps += r.items[i].rate_Hz;
    char classic[64];
    if (r.fd_only) {
      std::snprintf(classic, sizeof classic, "n/a (needs CAN FD frames)");
    } else {
      std::snprintf(classic, sizeof classic, "%.1f %%",
                    100.0 * can::bus_load(r.items, r.n, can::kClassic1M));
    }
    // On CAN FD the classic frames stay classic; FD frames switch bit rate.
    std::printf("| %s | %.0f | %s | %.1f %% |\n", r.name, fps, classic,
                100.0 * can::bus_load(r.items, r.n, can::kFd1M5M));
  }
  std::printf(
      "\nper frame (worst-case stuffing):\n\n| frame | bytes | format | us at 1/5 Mbit/s |\n"
      "|---|---|---|---|\n");
  for (const auto& m : can::kChosenMapping) {
    std::printf("| %s | %u | %s | %.1f |\n", m.name, m.payload_bytes, m.fd ? "FD+BRS" : "classic",
                1e6 * can::item_time_s(m, can::kFd1M5M));
  }
  return 0;
}

int merge(const std::string& dir, bool quiet) {
  sim::Log fw, plant, log;
  std::string err;
  if (!sim::read_rows_exact(dir + "/fw_rows.txt", fw, sim::RowHalf::kController, err) ||
      !sim::read_rows_exact(dir + "/plant_rows.txt", plant, sim::RowHalf::kPlant, err) ||
      !sim::merge_rows(fw, plant, log, err)) {
    return fail(err);
  }
  if (!sim::write_results(dir, log, err))
    return fail(err);
  if (!quiet)
    std::printf("ffdrive-fw: merged %zu rows into %s/log.csv, %s/metrics.json\n", log.size(),
                dir.c_str(), dir.c_str());
  return 0;
}

template <typename S>
struct Run {
  const Options& o;
  std::vector<JointVec<double>> q_points;
  sim::SessionConfig sc;
  sim::Progress* progress_ = nullptr;  // while over_socketcan runs

  int over_socketcan() {
    hal::SocketCanPort port(o.can_if.c_str());
    if (!port.open()) {
      return fail(sim::can_open_error(o.can_if, port.last_errno()));
    }
    sim::FirmwareSession<S> session(port, robot::nominal(), q_points, sc, q_points.front());
    sim::LineFile event_log(o.out + "/fw_log.txt");
    if (!event_log.ok())
      return fail("cannot write " + o.out + "/fw_log.txt");
    session.set_log(&event_log);
    // The ticks of the run: its --duration-s, or the script (rest, points, hold).
    const std::size_t expected =
        sc.max_ticks != 0u
            ? sc.max_ticks
            : static_cast<std::size_t>(static_cast<double>(q_points.size()) +
                                       (sc.settle_s + sc.after_stop_s) / kTick_s + 0.5);
    sim::Progress bar("run over " + o.can_if, expected, !o.quiet);
    progress_ = &bar;
    // Wait for the drive (its heartbeat) so that no SYNC goes out before it listens.
    if (!sim::wait_for_drive(port, session, 60'000'000'000ull))
      return fail("no heartbeat from the drive (node 1) within 60 s: is ffdrive-plant running?");

    std::string rt_note = "lockstep";
    double rtt_sum_us = 0.0, rtt_max_us = 0.0, period_max_us = 0.0;
    std::uint64_t rtt_n = 0, misses = 0;
    if (o.realtime) {
      // Rows and trace of the whole run before mlockall: the loop allocates nothing.
      session.reserve_rows(sc.max_ticks != 0u ? sc.max_ticks : 30'000u);
      rt_note = setup_realtime();
      const int tfd = timerfd_create(CLOCK_MONOTONIC, TFD_CLOEXEC);
      if (tfd < 0)
        return fail(std::string("timerfd_create: ") + std::strerror(errno));
      itimerspec its{};
      its.it_interval.tv_nsec = 1'000'000;
      its.it_value.tv_nsec = 1'000'000;
      timerfd_settime(tfd, 0, &its, nullptr);
      NsCycles cycles;
      sim::fast_ns();  // calibrated here, before the first tick
      std::uint64_t last_wake = 0;
      while (!session.done()) {
        std::uint64_t expirations = 0;
        if (read(tfd, &expirations, sizeof expirations) != sizeof expirations)
          continue;
        const std::uint64_t wake = sim::fast_ns();
        if (last_wake != 0) {
          const double period_us = static_cast<double>(wake - last_wake) * 1e-3;
          if (period_us > period_max_us)
            period_max_us = period_us;
        }
        last_wake = wake;
        if (expirations > 1) {
          misses += expirations - 1;
          session.add_deadline_misses(static_cast<std::uint32_t>(expirations - 1));
        }
        session.begin_tick();
        const std::uint64_t sync_ns = sim::fast_ns();
        const std::uint64_t deadline = sync_ns + o.deadline_us * 1000u;
        // Wait first, read then: the feedback cannot be there yet (saves a system call).
        while (!session.feedback_ready()) {
          const std::uint64_t t = sim::fast_ns();
          if (t >= deadline || !sim::wait_readable(port, deadline - t))
            break;
          session.drain();
        }
        if (session.feedback_ready()) {
          const double rtt = static_cast<double>(sim::fast_ns() - sync_ns) * 1e-3;
          rtt_sum_us += rtt;
          rtt_max_us = rtt > rtt_max_us ? rtt : rtt_max_us;
          ++rtt_n;
        }
        session.finish_tick(cycles);
        if (session.tick() % 100u == 0u || port.status() != hal::CanStatus::kOk)
          port.service();
        progress(session);
      }
      close(tfd);
    } else {
      sim::LockstepStats ls;
      std::string err;
      if (!sim::run_lockstep(port, session, 5'000'000'000ull, ls, err,
                             [this](const sim::FirmwareSession<S>& s) { progress(s); }))
        return fail(err);
      rtt_sum_us = ls.rtt_mean_us * static_cast<double>(ls.ticks);
      rtt_max_us = ls.rtt_max_us;
      rtt_n = ls.ticks;
    }
    const bool stop_sent = sim::stop_until_sent(port, session, 2'000'000'000ull);
    bar.finish(session.tick(), control::to_string(session.controller().state()));
    progress_ = nullptr;
    std::string err;
    if (!sim::write_rows_exact(o.out + "/fw_rows.txt", session.rows(), sim::RowHalf::kController))
      return fail("cannot write " + o.out + "/fw_rows.txt");
    if (!write_trace(o.out + "/fw_ticks.txt", session.trace()))
      return fail("cannot write " + o.out + "/fw_ticks.txt");
    const std::string report = sim::session_report(
        session.stats(), session.controller().status().state, session.controller().status().faults,
        session.completed(), session.failure(), o.realtime ? "realtime" : "lockstep", rt_note,
        misses, rtt_n ? rtt_sum_us / static_cast<double>(rtt_n) : 0.0, rtt_max_us, period_max_us,
        port.stats(), session.bus_state());
    const std::string full = report + limits_report(session);
    std::fputs(full.c_str(), stdout);
    if (!sim::write_text(o.out + "/fw_report.txt", full))
      return fail("cannot write " + o.out + "/fw_report.txt");
    if (!stop_sent)
      return fail("the NMT stop that ends the run did not go out within 2 s (port refused it)");
    return session.failed() ? 1 : 0;
  }

  // The largest torque command of the run beside its limit, and the watchdog's tolerance.
  static std::string limits_report(const sim::FirmwareSession<S>& session) {
    const auto& cfg = session.controller().config();
    std::string r = "watchdog_ticks=" + std::to_string(cfg.watchdog_ticks) + "\n";
    std::string peak = "max_abs_torque_Nm=", limit = "torque_limit_Nm=";
    char buf[32];
    for (Eigen::Index j = 0; j < static_cast<Eigen::Index>(kNumJoints); ++j) {
      double m = 0.0;
      bool finite = true;
      for (const sim::LogRow& row : session.rows()) {
        const double t = row.tau_command_Nm(j);
        finite = finite && std::isfinite(t);
        m = std::abs(t) > m ? std::abs(t) : m;
      }
      std::snprintf(buf, sizeof buf, "%s%.6g", j ? "," : "", finite ? m : std::nan(""));
      peak += buf;
      std::snprintf(buf, sizeof buf, "%s%.6g", j ? "," : "",
                    static_cast<double>(cfg.torque_limit_Nm(j)));
      limit += buf;
    }
    return r + peak + "\n" + limit + "\n";
  }

  // One line per tick: what the firmware decided about the feedback (the hil checks judge each
  // reaction to a gap from it, docs/hil.md).
  static bool write_trace(const std::string& path, const std::vector<sim::TickTrace>& trace) {
    std::FILE* f = std::fopen(path.c_str(), "w");
    if (f == nullptr)
      return false;
    std::fprintf(f, "tick fresh stale_ticks state faults controlword\n");
    for (std::size_t k = 0; k < trace.size(); ++k) {
      const sim::TickTrace& t = trace[k];
      std::fprintf(f, "%zu %d %u %u 0x%03x 0x%04x\n", k, t.feedback_fresh ? 1 : 0,
                   static_cast<unsigned>(t.stale_ticks), static_cast<unsigned>(t.state),
                   static_cast<unsigned>(t.faults), static_cast<unsigned>(t.controlword));
    }
    return std::fclose(f) == 0;
  }

  static std::string setup_realtime() {
    std::string note;
    sched_param sp{};
    sp.sched_priority = 50;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) == 0)
      note = "SCHED_FIFO 50";
    else
      note = std::string("SCHED_OTHER (SCHED_FIFO refused: ") + std::strerror(errno) + ")";
    if (mlockall(MCL_CURRENT | MCL_FUTURE) == 0)
      note += ", memory locked";
    return note;
  }

  void progress(const sim::FirmwareSession<S>& s) {
    if (progress_ != nullptr)
      progress_->update(s.tick(), control::to_string(s.controller().state()));
  }

  int inproc() {
    sim::BusRunConfig cfg;
    cfg.session = sc;
    cfg.use_float = o.use_float;
    cfg.plant.seed = o.seed;
    cfg.plant.payload_kg = o.payload_kg;
    sim::LineFile event_log(o.out + "/fw_log.txt");
    if (!event_log.ok())
      return fail("cannot write " + o.out + "/fw_log.txt");
    cfg.log = &event_log;
    const sim::BusRunResult r = sim::run_over_memory_bus(q_points, cfg);
    if (!sim::write_rows_exact(o.out + "/fw_rows.txt", r.controller_rows,
                               sim::RowHalf::kController) ||
        !sim::write_rows_exact(o.out + "/plant_rows.txt", r.plant_rows, sim::RowHalf::kPlant)) {
      return fail("cannot write the row files into " + o.out);
    }
    std::string err;
    if (!r.log.empty() && !sim::write_results(o.out, r.log, err))
      return fail(err);
    std::printf("inproc_ok=%d\ncompleted=%d\nticks=%zu\nmessage=%s\nrejected=%u\n", r.ok ? 1 : 0,
                r.completed ? 1 : 0, r.log.size(), r.message.c_str(), r.session.rejects.total);
    // The wire carries motor-side torque (docs/protocol.md): a reader of a capture needs N.
    const robot::Description& d = robot::nominal();
    std::printf("gear_ratio=");
    for (std::size_t j = 0; j < kNumJoints; ++j)
      std::printf(j == 0 ? "%.17g" : ",%.17g", d.drives[j].gear_ratio);
    std::printf("\n");
    return r.ok ? 0 : 1;
  }
};

template <typename S>
int run_main(const Options& o, std::vector<JointVec<double>> q_points) {
  Run<S> run{o, std::move(q_points), {}, nullptr};
  run.sc.method = o.method;
  run.sc.scripted = !o.commands;
  run.sc.auto_enable = o.auto_enable;
  run.sc.settle_s = o.settle_s;
  run.sc.after_stop_s = o.after_stop_s;
  run.sc.feedback_timeout_ticks = static_cast<std::uint32_t>(o.feedback_timeout);
  run.sc.payload = sim::payload_from_mass(o.payload_kg);
  if (!o.params_file.empty()) {
    run.sc.use_arm_params = true;
    run.sc.arm_params = o.params.arm_params();
    if (!o.payload_given)
      run.sc.payload = o.params.payload;
  }
  run.sc.max_ticks =
      o.duration_s > 0.0 ? static_cast<std::uint32_t>(o.duration_s / kTick_s + 0.5) : 0u;
  return o.inproc ? run.inproc() : run.over_socketcan();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "The firmware core on the host with the SocketCAN HAL (docs/hil.md): plans the gate path "
      "(or --path) and runs it against the six-axis drive (ffdrive-plant) over CAN, in "
      "lockstep or in real time; or the same run in one process, the merge of the two "
      "programs' row files, a candump log decoder, the bus-load table.",
      kProgram};
  Options o;
  add_options(app, o);
  cli::configure(app,
                 "1 the run failed (a fault latched, the script did not complete; --inproc: "
                 "the run over the memory bus did not end as it should)");
  if (const int rc = cli::parse(app, argc, argv); rc >= 0)
    return rc;
  if (const int rc = check_options(app, o); rc >= 0)
    return rc;
  if (o.bus_load)
    return print_bus_load();
  if (!o.decode_file.empty()) {
    std::string err;
    if (!sim::decode_candump_file(o.decode_file, stdout, err))
      return fail(err);
    return 0;
  }
  if (!o.merge_dir.empty())
    return merge(o.merge_dir, o.quiet);

  std::vector<JointVec<double>> q_points;
  std::string err;
  if (!sim::plan_for_run(o.points_file, o.path_list, q_points, err))
    return fail(err);
  // The plan is made: now the output folder.
  std::error_code ec;
  std::filesystem::create_directories(o.out, ec);
  if (ec)
    return fail("cannot create --out '" + o.out + "': " + ec.message());
  if (!o.quiet)
    std::fprintf(stderr, "ffdrive-fw: %zu points planned (%.3f s)\n", q_points.size(),
                 static_cast<double>(q_points.size()) * kTick_s);
  return o.use_float ? run_main<float>(o, std::move(q_points))
                     : run_main<double>(o, std::move(q_points));
}
