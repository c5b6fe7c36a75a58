// Teach-point CSV reader (see teach_points.hpp).

#include "ffdrive/sim/teach_points.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>
#include <system_error>

#include "ffdrive/robot/ik.hpp"

namespace ffdrive::sim {

namespace {

constexpr std::array<std::string_view, 7> kColumns = {"name",      "x_mm",     "y_mm",     "z_mm",
                                                      "alpha_deg", "beta_deg", "gamma_deg"};

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) {
    s.remove_prefix(1);
  }
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) {
    s.remove_suffix(1);
  }
  return s;
}

std::vector<std::string_view> split(std::string_view line, char sep) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    const std::size_t pos = line.find(sep, start);
    if (pos == std::string_view::npos) {
      out.push_back(trim(line.substr(start)));
      return out;
    }
    out.push_back(trim(line.substr(start, pos - start)));
    start = pos + 1;
  }
}

TeachError make_error(TeachErrorCode code, const std::string& file, int line,
                      std::string_view field, std::string message) {
  TeachError e;
  e.code = code;
  e.file = file;
  e.line = line;
  e.field = std::string(field);
  e.message = std::move(message);
  return e;
}

bool valid_name(std::string_view n) {
  if (n.empty() || n.size() > 32) {
    return false;
  }
  for (char c : n) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-';
    if (!ok) {
      return false;
    }
  }
  return true;
}

}  // namespace

const TeachPoint* TeachPoints::find(std::string_view name) const {
  for (const TeachPoint& p : points) {
    if (p.name == name) {
      return &p;
    }
  }
  return nullptr;
}

robot::Pose<double> teach_point_pose(const TeachPoint& p) {
  return robot::teach_pose(p.x_mm, p.y_mm, p.z_mm, p.alpha_deg, p.beta_deg, p.gamma_deg);
}

std::string TeachError::what() const {
  if (ok()) {
    return "ok";
  }
  std::ostringstream s;
  s << file;
  if (line > 0) {
    s << ":" << line;
  }
  s << ": ";
  if (!field.empty()) {
    s << "field '" << field << "': ";
  }
  s << message;
  return s.str();
}

TeachError parse_teach_points(std::string_view text, const std::string& source, TeachPoints& out) {
  TeachPoints result;
  result.source = source;
  bool header_seen = false;
  int line_no = 0;
  std::size_t start = 0;
  while (start <= text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) {
      end = text.size();
    }
    const std::string_view raw = text.substr(start, end - start);
    start = end + 1;
    ++line_no;
    const std::string_view line = trim(raw);
    if (line.empty() || line.front() == '#') {
      if (end == text.size()) {
        break;
      }
      continue;
    }
    const std::vector<std::string_view> f = split(line, ',');
    if (!header_seen) {
      bool match = f.size() == kColumns.size();
      for (std::size_t i = 0; match && i < f.size(); ++i) {
        match = f[i] == kColumns[i];
      }
      if (!match) {
        return make_error(TeachErrorCode::kBadHeader, source, line_no, "",
                          "expected the header '" + std::string(kTeachPointsHeader) + "', found '" +
                              std::string(line) + "'");
      }
      header_seen = true;
      continue;
    }
    if (f.size() != kColumns.size()) {
      return make_error(TeachErrorCode::kColumnCount, source, line_no,
                        f.size() > kColumns.size() ? "" : kColumns[f.size()],
                        "expected " + std::to_string(kColumns.size()) + " columns, found " +
                            std::to_string(f.size()));
    }
    TeachPoint p;
    p.line = line_no;
    if (!valid_name(f[0])) {
      return make_error(
          TeachErrorCode::kBadName, source, line_no, "name",
          "'" + std::string(f[0]) + "' is not a point name (1-32 characters of A-Z a-z 0-9 _ -)");
    }
    p.name = std::string(f[0]);
    if (const TeachPoint* prev = result.find(p.name)) {
      return make_error(TeachErrorCode::kDuplicateName, source, line_no, "name",
                        "duplicate point '" + p.name + "' (first defined on line " +
                            std::to_string(prev->line) + ")");
    }
    std::array<double*, 6> dst = {&p.x_mm,      &p.y_mm,     &p.z_mm,
                                  &p.alpha_deg, &p.beta_deg, &p.gamma_deg};
    for (std::size_t i = 0; i < 6; ++i) {
      const std::string_view v = f[i + 1];
      // from_chars takes no leading '+'; a user's "+12.5" is still a number.
      const std::string_view digits = v.size() > 1 && v.front() == '+' ? v.substr(1) : v;
      double x = 0.0;
      const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), x);
      if (digits.empty() || (v.front() == '+' && digits.front() == '-') || ec != std::errc() ||
          ptr != digits.data() + digits.size()) {
        return make_error(TeachErrorCode::kNotANumber, source, line_no, kColumns[i + 1],
                          "not a number: '" + std::string(v) + "' (point '" + p.name + "')");
      }
      if (!std::isfinite(x)) {
        return make_error(TeachErrorCode::kNotFinite, source, line_no, kColumns[i + 1],
                          "not a finite number: '" + std::string(v) + "' (point '" + p.name + "')");
      }
      *dst[i] = x;
    }
    result.points.push_back(p);
    if (end == text.size()) {
      break;
    }
  }
  if (!header_seen) {
    return make_error(TeachErrorCode::kEmptyFile, source, 0, "",
                      "no header line (expected '" + std::string(kTeachPointsHeader) + "')");
  }
  if (result.points.empty()) {
    return make_error(TeachErrorCode::kEmptyFile, source, 0, "",
                      "no teach points after the header");
  }
  out = std::move(result);
  return TeachError{};
}

TeachError load_teach_points(const std::string& path, TeachPoints& out) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return make_error(TeachErrorCode::kCannotOpen, path, 0, "", "cannot open the file");
  }
  std::ostringstream buf;
  buf << in.rdbuf();
  return parse_teach_points(buf.str(), path, out);
}

TeachError check_path_names(const TeachPoints& points, const std::vector<std::string>& path) {
  if (path.empty()) {
    return make_error(TeachErrorCode::kEmptyPath, points.source, 0, "path", "the path is empty");
  }
  for (std::size_t i = 0; i < path.size(); ++i) {
    if (points.find(path[i]) == nullptr) {
      std::string known;
      for (const TeachPoint& p : points.points) {
        known += (known.empty() ? "" : ", ") + p.name;
      }
      return make_error(TeachErrorCode::kUnknownName, points.source, 0,
                        "path[" + std::to_string(i) + "]",
                        "unknown point '" + path[i] + "' (the file defines " + known + ")");
    }
  }
  return TeachError{};
}

std::vector<std::string> split_path(std::string_view list) {
  std::vector<std::string> out;
  for (std::string_view n : split(list, ',')) {
    out.emplace_back(n);
  }
  return out;
}

std::vector<std::string> default_gate_path() {
  return {"p3", "p7", "p8", "p5"};
}

std::string default_gate_points_file() {
  // This file is host_sim/src/teach_points.cpp; the data sits in host_sim/data/.
  std::string here = __FILE__;
  const std::size_t slash = here.find_last_of('/');
  here = slash == std::string::npos ? std::string(".") : here.substr(0, slash);
  return here + "/../data/gate_points.csv";
}

}  // namespace ffdrive::sim
