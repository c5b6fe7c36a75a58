// Shared plumbing of ffdrive-fw and ffdrive-plant (host only).
#include "ffdrive/sim/can_setup.hpp"

#include <cerrno>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "ffdrive/sim/metrics.hpp"
#include "ffdrive/sim/planner.hpp"
#include "ffdrive/sim/teach_points.hpp"

namespace ffdrive::sim {

LineFile::LineFile(const std::string& path) : file_(std::fopen(path.c_str(), "w")) {}
LineFile::~LineFile() {
  if (file_ != nullptr)
    std::fclose(file_);
}
void LineFile::write(const char* line) {
  if (file_ == nullptr)
    return;
  std::fputs(line, file_);
  std::fputc('\n', file_);
  std::fflush(file_);
}

bool plan_for_run(const std::string& points_file, const std::string& path_list,
                  std::vector<JointVec<double>>& q_points, std::string& error) {
  TeachPoints points;
  const std::string file = points_file.empty() ? default_gate_points_file() : points_file;
  if (const TeachError e = load_teach_points(file, points); !e.ok()) {
    error = e.what();
    return false;
  }
  const std::vector<std::string> path =
      path_list.empty() ? default_gate_path() : split_path(path_list);
  if (const TeachError e = check_path_names(points, path); !e.ok()) {
    error = e.what();
    return false;
  }
  const PlanResult plan = plan_path(points, path, PlanOptions{}, q_points);
  if (!plan.ok()) {
    error = "plan refused: " + plan.message;
    return false;
  }
  return true;
}

bool parse_method(const std::string& s, control::Method& out) {
  if (s == "pd")
    out = control::Method::kPd;
  else if (s == "gravity")
    out = control::Method::kGravity;
  else if (s == "complete")
    out = control::Method::kComplete;
  else
    return false;
  return true;
}

bool write_results(const std::string& dir, const Log& log, std::string& error) {
  if (!write_csv(dir + "/log.csv", log)) {
    error = "cannot write " + dir + "/log.csv";
    return false;
  }
  const MethodMetrics m = compute_metrics(log);
  if (!write_metrics_json(dir + "/metrics.json", {{"can", m}})) {
    error = "cannot write " + dir + "/metrics.json";
    return false;
  }
  return true;
}

std::string can_open_error(const std::string& ifname, int err) {
  std::string m = "cannot open CAN interface '" + ifname + "': " + std::strerror(err);
  if (err == EAFNOSUPPORT || err == EPROTONOSUPPORT)
    m += " (this kernel has no SocketCAN: run both programs inside User-Mode Linux, "
         "scripts/hil-run.sh, docs/hil.md)";
  else if (err == ENODEV)
    m += " (create it: ip link add dev " + ifname + " type vcan; ip link set " + ifname +
         " mtu 72; ip link set up " + ifname + ")";
  else
    m += " (is it up, with mtu 72 for CAN FD? docs/hil.md)";
  return m;
}

bool write_text(const std::string& path, const std::string& text) {
  std::FILE* f = std::fopen(path.c_str(), "w");
  if (f == nullptr)
    return false;
  const bool ok = std::fputs(text.c_str(), f) >= 0;
  return std::fclose(f) == 0 && ok;
}

std::string session_report(const SessionStats& s, control::State state, std::uint32_t faults,
                           bool completed, const std::string& failure, const char* mode,
                           const std::string& realtime_note, std::uint64_t deadline_misses,
                           double rtt_mean_us, double rtt_max_us, double period_max_us,
                           const hal::SocketCanStats& port, hal::CanBusState bus_state) {
  std::string r;
  char buf[256];
  auto kv = [&](const char* k, const char* fmt, auto v) {
    std::snprintf(buf, sizeof buf, "%s=", k);
    r += buf;
    std::snprintf(buf, sizeof buf, fmt, v);
    r += buf;
    r += '\n';
  };
  kv("mode", "%s", mode);
  kv("scheduling", "%s", realtime_note.c_str());
  kv("ticks", "%u", s.ticks);
  kv("deadline_misses", "%" PRIu64, deadline_misses);
  kv("feedback_on_time", "%u", s.feedback_on_time);
  kv("feedback_late", "%u", s.feedback_late);
  kv("max_late_run", "%u", s.max_late_run);
  kv("stale_feedback", "%u", s.stale_feedback);
  kv("feedback_lost", "%u", s.feedback_seq.lost);
  kv("rtt_mean_us", "%.1f", rtt_mean_us);
  kv("rtt_max_us", "%.1f", rtt_max_us);
  kv("period_max_us", "%.1f", period_max_us);
  kv("commands", "%u", s.commands);
  kv("commands_refused", "%u", s.commands_refused);
  kv("rejected", "%u", s.rejects.total);
  for (int i = 1; i < can::kNumRejects; ++i) {
    if (s.rejects.by_reason[static_cast<std::size_t>(i)] != 0u) {
      std::snprintf(buf, sizeof buf, "rejected_%d=%u (%s)\n", i,
                    s.rejects.by_reason[static_cast<std::size_t>(i)],
                    can::to_string(static_cast<can::Reject>(i)));
      r += buf;
    }
  }
  kv("ignored", "%u", s.ignored);
  kv("emcy_sent", "%u", s.emcy_sent);
  kv("drive_emcy", "%u", s.drive_emcy);
  kv("send_failures", "%u", s.send_failures);
  kv("encode_failures", "%u", s.encode_failures);
  kv("port_buffer_full", "%" PRIu64, port.buffer_full);
  kv("port_error_frames", "%" PRIu64, port.error_frames);
  kv("port_network_down", "%" PRIu64, port.network_down);
  kv("port_gone", "%" PRIu64, port.gone);
  kv("port_reopens", "%" PRIu64, port.reopens);
  kv("port_replaced", "%" PRIu64, port.replaced);
  r += bus_report(s.bus, bus_state, port);
  kv("final_state", "%s", control::to_string(state));
  kv("faults", "0x%x", faults);
  kv("completed", "%d", completed ? 1 : 0);
  kv("failure", "%s", failure.c_str());
  return r;
}

std::string bus_report(const BusStateStats& node, hal::CanBusState state,
                       const hal::SocketCanStats& port) {
  std::string r;
  char buf[96];
  auto kv = [&](const char* k, unsigned long long v) {
    std::snprintf(buf, sizeof buf, "%s=%llu\n", k, v);
    r += buf;
  };
  kv("bus_rx_errors", node.rx_errors);
  kv("bus_error_bursts", node.error_bursts);
  kv("bus_transitions", node.transitions);
  kv("bus_to_error_active", node.to_error_active);
  kv("bus_to_error_warning", node.to_error_warning);
  kv("bus_to_error_passive", node.to_error_passive);
  kv("bus_to_bus_off", node.to_bus_off);
  kv("bus_emcy_sent", node.emcy_sent);
  r += std::string("bus_state=") + hal::to_string(state) + "\n";
  kv("port_err_tx_timeout", port.err_tx_timeout);
  kv("port_err_lost_arbitration", port.err_lost_arbitration);
  kv("port_err_controller", port.err_controller);
  kv("port_err_protocol", port.err_protocol);
  kv("port_err_transceiver", port.err_transceiver);
  kv("port_err_ack", port.err_ack);
  kv("port_err_bus_off", port.bus_off);
  kv("port_err_bus_error", port.err_bus_error);
  kv("port_err_restarted", port.err_restarted);
  kv("port_err_other", port.err_other);
  kv("port_state_changes", port.state_changes);
  kv("port_to_error_active", port.to_error_active);
  kv("port_to_error_warning", port.to_error_warning);
  kv("port_to_error_passive", port.to_error_passive);
  kv("port_to_bus_off", port.to_bus_off);
  return r;
}

}  // namespace ffdrive::sim
