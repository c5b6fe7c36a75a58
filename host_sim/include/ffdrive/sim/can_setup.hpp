#pragma once
// Shared plumbing of the two CAN programs (host only): the plan both start from, the method name,
// results and the end-of-run report (key=value lines, read by the hil tests).

#include <cstdio>
#include <string>
#include <vector>

#include "ffdrive/control/config.hpp"
#include "ffdrive/hal/socketcan.hpp"
#include "ffdrive/sim/can_session.hpp"
#include "ffdrive/sim/log.hpp"

namespace ffdrive::sim {

// Plans `path_list` ("" = the gate path p3,p7,p8,p5) over `points_file` ("" = Table 2). Both
// programs call it: the plant is placed at the first point, the firmware runs the points.
bool plan_for_run(const std::string& points_file, const std::string& path_list,
                  std::vector<JointVec<double>>& q_points, std::string& error);

// The firmware node's event log as a text file, one line per event, flushed at once (a crash
// keeps what was logged). A file that cannot be opened makes ok() false and writes nothing.
class LineFile final : public hal::Log {
 public:
  explicit LineFile(const std::string& path);
  ~LineFile();
  LineFile(const LineFile&) = delete;
  LineFile& operator=(const LineFile&) = delete;
  void write(const char* line) override;
  bool ok() const { return file_ != nullptr; }

 private:
  std::FILE* file_ = nullptr;
};
bool parse_method(const std::string& s, control::Method& out);

// DIR/log.csv and DIR/metrics.json (method "can") from a merged log.
bool write_results(const std::string& dir, const Log& log, std::string& error);
bool write_text(const std::string& path, const std::string& text);
// "cannot open CAN interface 'vcan0': No such device (...hint...)" for a failed open().
std::string can_open_error(const std::string& ifname, int err);

std::string session_report(const SessionStats& s, control::State state, std::uint32_t faults,
                           bool completed, const std::string& failure, const char* mode,
                           const std::string& realtime_note, std::uint64_t deadline_misses,
                           double rtt_mean_us, double rtt_max_us, double period_max_us,
                           const hal::SocketCanStats& port, hal::CanBusState bus_state);
// The CAN error lines both programs print: what the node saw (error frames skipped, bus-state
// changes, EMCYs, the state at the end) and the port's error frames by class and state
// changes (bus_* and port_err_* / port_to_* keys).
std::string bus_report(const BusStateStats& node, hal::CanBusState state,
                       const hal::SocketCanStats& port);

}  // namespace ffdrive::sim
