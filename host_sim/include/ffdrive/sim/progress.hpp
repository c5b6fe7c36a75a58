#pragma once
// Progress of a long phase on stderr (host programs): "LABEL: tick K / N". On a terminal one
// line redrawn in place; otherwise (a log file, a pipe) whole lines at each quarter of the
// phase, so that logs hold no '\r'. Disabled (--quiet), it prints nothing.

#include <cstddef>
#include <cstdio>
#include <string>

namespace ffdrive::sim {

class Progress {
 public:
  // `total` 0: not known in advance (lines every kLineEvery ticks off a terminal).
  Progress(std::string label, std::size_t total, bool enabled, std::FILE* out = stderr);
  ~Progress();  // finishes the phase when finish() was not called
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  // Cheap when nothing is due. `note` (e.g. a state name) follows the count.
  void update(std::size_t done, const char* note = nullptr);
  void finish(std::size_t done, const char* note = nullptr);

  static constexpr std::size_t kLineEvery = 5000;

 private:
  void print(std::size_t done, const char* note, bool last);

  std::string label_;
  std::size_t total_;
  bool enabled_;
  bool terminal_;
  std::FILE* out_;
  std::size_t next_ = 0;  // the count at which the next line or redraw is due
  std::size_t last_done_ = 0;
  bool finished_ = false;
};

}  // namespace ffdrive::sim
