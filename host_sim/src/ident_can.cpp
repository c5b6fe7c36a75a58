// The identification data run over SocketCAN (sim/ident.hpp, docs/identification.md).
#include <cstdio>

#include "ffdrive/hal/socketcan.hpp"
#include "ffdrive/sim/can_lockstep.hpp"
#include "ffdrive/sim/can_session.hpp"
#include "ffdrive/sim/can_setup.hpp"
#include "ffdrive/sim/ident.hpp"
#include "ffdrive/sim/progress.hpp"

namespace ffdrive::sim {

IdentData run_points_over_can(const std::string& ifname,
                              const std::vector<JointVec<double>>& points, const RunOptions& opt,
                              std::string* message, CanRunReport* report) {
  auto failed = [&](const std::string& why) {
    if (message != nullptr)
      *message = why;
    return IdentData{};
  };
  if (points.size() < 2)
    return failed("the excitation needs at least two joint points");
  hal::SocketCanPort port(ifname.c_str());
  if (!port.open())
    return failed(can_open_error(ifname, port.last_errno()));

  // As run_points: the nominal arm told the run's payload, a double controller (the decoded angle
  // is the encoder count exactly scaled), rest before and after the motion longer than the filter's
  // trim.
  SessionConfig sc;
  sc.method = opt.method;
  sc.settle_s = 0.5;
  sc.after_stop_s = 0.5;
  sc.expect_torque_actual = true;
  sc.payload = payload_from_mass(opt.payload_kg);  // the known payload the drive carries
  FirmwareSession<double> session(port, robot::nominal(), points, sc, points.front());
  if (!wait_for_drive(port, session, 60'000'000'000ull))
    return failed("no heartbeat from the drive (node 1) on " + ifname +
                  " within 60 s: is `ffdrive-plant --can " + ifname +
                  " --torque-actual --excitation FILE` running?");

  LockstepStats ls;
  std::string err;
  // The session's ticks: the points plus its rest before and after the motion.
  const auto expected_ticks = static_cast<std::size_t>(
      static_cast<double>(points.size()) + (sc.settle_s + sc.after_stop_s) / kTick_s + 0.5);
  Progress progress("data run over " + ifname, expected_ticks, opt.progress);
  bool ran = run_lockstep(port, session, 5'000'000'000ull, ls, err,
                          [&](const FirmwareSession<double>& s) { progress.update(s.tick()); });
  progress.finish(session.tick());
  if (ran && !stop_until_sent(port, session, 2'000'000'000ull)) {
    ran = false;
    err = "the NMT stop that ends the run did not go out within 2 s (port refused it)";
  }
  const SessionStats& st = session.stats();
  if (report != nullptr) {
    report->ticks = st.ticks;
    report->torque_frames = st.torque_on_time;
    report->rejected = st.rejects.total;
    report->stale = st.stale_feedback + st.stale_torque;
    report->rtt_mean_us = ls.rtt_mean_us;
    report->rtt_max_us = ls.rtt_max_us;
  }
  if (!ran) {
    if (session.feedback_ready() && !session.inputs_ready())
      err +=
          " (start ffdrive-plant with --torque-actual: the identification needs the measured "
          "torque)";
    return failed(err);
  }
  if (!session.completed())
    return failed(session.failure().empty() ? "the excitation did not run to its end"
                                            : session.failure());
  if (st.torque_missing != 0u)
    return failed(std::to_string(st.torque_missing) + " ticks without the drive's torque actual");

  Log log = session.rows();
  for (std::size_t i = 0; i < log.size(); ++i)
    log[i].time_s = static_cast<double>(i) * kTick_s;  // the tick is the bus's time
  return ident_data_from_log(log, robot::nominal(), opt);
}

}  // namespace ffdrive::sim
