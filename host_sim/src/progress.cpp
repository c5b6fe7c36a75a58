#include "ffdrive/sim/progress.hpp"

#include <unistd.h>

#include <utility>

namespace ffdrive::sim {

namespace {

// Redraws on a terminal: often enough to look alive, rarely enough to cost nothing.
constexpr std::size_t kRedrawEvery = 500;

}  // namespace

Progress::Progress(std::string label, std::size_t total, bool enabled, std::FILE* out)
    : label_(std::move(label)),
      total_(total),
      enabled_(enabled),
      terminal_(enabled && isatty(fileno(out)) == 1),
      out_(out) {
  if (!enabled_)
    return;
  next_ = terminal_ ? kRedrawEvery : (total_ != 0 ? (total_ + 3) / 4 : kLineEvery);
}

Progress::~Progress() {
  if (enabled_ && !finished_)
    finish(last_done_);
}

void Progress::update(std::size_t done, const char* note) {
  last_done_ = done;
  if (!enabled_ || done < next_)
    return;
  if (terminal_) {
    next_ = done + kRedrawEvery;
  } else if (total_ != 0) {
    // The next quarter after `done`; the last line is finish()'s.
    const std::size_t quarter = (total_ + 3) / 4;
    next_ = (done / quarter + 1) * quarter;
    if (next_ >= total_)
      next_ = static_cast<std::size_t>(-1);
  } else {
    next_ = (done / kLineEvery + 1) * kLineEvery;
  }
  print(done, note, false);
}

void Progress::finish(std::size_t done, const char* note) {
  last_done_ = done;
  if (!enabled_ || finished_)
    return;
  finished_ = true;
  print(done, note, true);
}

void Progress::print(std::size_t done, const char* note, bool last) {
  std::string count = "tick " + std::to_string(done);
  if (total_ != 0)
    count += " / " + std::to_string(total_);
  if (note != nullptr && *note != '\0')
    count += std::string("  ") + note;
  if (terminal_) {
    // Padded: a shorter redraw must cover the longer one before it.
    std::fprintf(out_, "\r  %s: %-40s%s", label_.c_str(), count.c_str(), last ? "\n" : "");
  } else if (last) {
    std::fprintf(out_, "  %s: %s, done\n", label_.c_str(), count.c_str());
  } else {
    const int pct = total_ != 0 ? static_cast<int>(100 * done / total_) : -1;
    if (pct >= 0)
      std::fprintf(out_, "  %s: %s (%d %%)\n", label_.c_str(), count.c_str(), pct);
    else
      std::fprintf(out_, "  %s: %s\n", label_.c_str(), count.c_str());
  }
  std::fflush(out_);
}

}  // namespace ffdrive::sim
