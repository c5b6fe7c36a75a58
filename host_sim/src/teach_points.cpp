// Teach-point CSV reader (see teach_points.hpp).

#include "ffdrive/sim/teach_points.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <system_error>
#include <unordered_map>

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

// Bytes a terminal hides or mangles (controls, non-ASCII such as a byte-order mark or a no-break
// space) and the backslash itself as \xNN: two strings that differ never print alike.
std::string visible(std::string_view s) {
  std::string out;
  out.reserve(s.size());
  for (const char c : s) {
    const auto b = static_cast<unsigned char>(c);
    if (b < 0x20 || b >= 0x7F || c == '\\') {
      char hex[5];
      std::snprintf(hex, sizeof hex, "\\x%02X", static_cast<unsigned>(b));
      out += hex;
    } else {
      out += c;
    }
  }
  return out;
}

enum class QuoteError { kNone, kUnclosed, kStray, kAfterClose };

// Splits one line into fields the way spreadsheets write CSV: a field may sit in double quotes
// (a doubled "" inside is a quote, a comma inside is text); spaces around a field, inside or
// outside its quotes, are dropped. Fields are views into `line` without their quotes. On a quote
// error, `fields` holds the fields before the bad one and `bad` the bad one as written.
QuoteError split_csv(std::string_view line, std::vector<std::string_view>& fields,
                     std::string_view& bad) {
  fields.clear();
  const auto blank = [](char c) { return c == ' ' || c == '\t' || c == '\r'; };
  std::size_t i = 0;
  while (true) {
    const std::size_t field_start = i;
    while (i < line.size() && blank(line[i])) {
      ++i;
    }
    if (i < line.size() && line[i] == '"') {
      const std::size_t open = i++;
      bool closed = false;
      for (; i < line.size(); ++i) {
        if (line[i] == '"') {
          if (i + 1 < line.size() && line[i + 1] == '"') {
            ++i;  // "" is a quote inside the field
            continue;
          }
          closed = true;
          break;
        }
      }
      if (!closed) {
        bad = trim(line.substr(field_start));
        return QuoteError::kUnclosed;
      }
      const std::string_view value = trim(line.substr(open + 1, i - open - 1));
      ++i;  // past the closing quote
      while (i < line.size() && blank(line[i])) {
        ++i;
      }
      if (i < line.size() && line[i] != ',') {
        bad =
            trim(line.substr(field_start, std::min(line.find(',', i), line.size()) - field_start));
        return QuoteError::kAfterClose;
      }
      fields.push_back(value);
    } else {
      const std::size_t comma = std::min(line.find(',', i), line.size());
      const std::string_view value = trim(line.substr(i, comma - i));
      if (value.find('"') != std::string_view::npos) {
        bad = value;
        return QuoteError::kStray;
      }
      fields.push_back(value);
      i = comma;
    }
    if (i >= line.size()) {
      return QuoteError::kNone;
    }
    ++i;  // past the comma
  }
}

std::string quote_problem(QuoteError q) {
  switch (q) {
    case QuoteError::kUnclosed:
      return "no closing quote";
    case QuoteError::kStray:
      return "a quote inside a field that does not start with one";
    case QuoteError::kAfterClose:
      return "text after the closing quote";
    case QuoteError::kNone:
      break;
  }
  return "";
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
  // Spreadsheets save "CSV UTF-8" with a byte-order mark; it is not part of the header.
  constexpr std::string_view kUtf8Bom = "\xEF\xBB\xBF";
  if (text.substr(0, kUtf8Bom.size()) == kUtf8Bom) {
    text.remove_prefix(kUtf8Bom.size());
  } else if (text.substr(0, 2) == "\xFF\xFE" || text.substr(0, 2) == "\xFE\xFF") {
    return make_error(TeachErrorCode::kBadHeader, source, 1, "",
                      "the file is UTF-16 text (starts with '" + visible(text.substr(0, 2)) +
                          "'); save it as UTF-8 CSV");
  }
  TeachPoints result;
  result.source = source;
  // Sized once from the line count (bounded by the limit): no regrowth on large files.
  const auto lines = static_cast<std::size_t>(std::count(text.begin(), text.end(), '\n')) + 1;
  result.points.reserve(std::min(lines, kMaxTeachPoints));
  // Name -> line of its first definition; the views point into `text`, which outlives the parse.
  std::unordered_map<std::string_view, int> first_line;
  first_line.reserve(std::min(lines, kMaxTeachPoints));
  std::vector<std::string_view> f;
  f.reserve(kColumns.size() + 1);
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
    std::string_view bad;
    const QuoteError q = split_csv(line, f, bad);
    if (!header_seen) {
      // A spreadsheet may quote the header too; any other difference is shown byte for byte.
      bool match = q == QuoteError::kNone && f.size() == kColumns.size();
      std::string detail;
      for (std::size_t i = 0; q == QuoteError::kNone && i < std::min(f.size(), kColumns.size());
           ++i) {
        if (f[i] != kColumns[i]) {
          match = false;
          detail = "; column " + std::to_string(i + 1) + " is '" + visible(f[i]) + "', expected '" +
                   std::string(kColumns[i]) + "'";
          break;
        }
      }
      if (!match) {
        if (q != QuoteError::kNone) {
          detail = "; " + quote_problem(q) + " in '" + visible(bad) + "'";
        } else if (detail.empty()) {
          detail = "; " + std::to_string(f.size()) + " columns, expected " +
                   std::to_string(kColumns.size());
        }
        return make_error(TeachErrorCode::kBadHeader, source, line_no, "",
                          "expected the header '" + std::string(kTeachPointsHeader) + "', found '" +
                              visible(line) + "'" + detail);
      }
      header_seen = true;
      continue;
    }
    if (result.points.size() == kMaxTeachPoints) {
      return make_error(TeachErrorCode::kTooManyRows, source, line_no, "",
                        "more than " + std::to_string(kMaxTeachPoints) +
                            " points: this line is point " + std::to_string(kMaxTeachPoints + 1) +
                            " (the limit per file; split the file)");
    }
    if (q != QuoteError::kNone) {
      return make_error(TeachErrorCode::kBadQuote, source, line_no,
                        f.size() < kColumns.size() ? kColumns[f.size()] : "",
                        "unbalanced quote: " + quote_problem(q) + " in '" + visible(bad) + "'");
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
          "'" + visible(f[0]) + "' is not a point name (1-32 characters of A-Z a-z 0-9 _ -)");
    }
    if (const auto [it, fresh] = first_line.try_emplace(f[0], line_no); !fresh) {
      return make_error(TeachErrorCode::kDuplicateName, source, line_no, "name",
                        "duplicate point '" + std::string(f[0]) + "': first defined on line " +
                            std::to_string(it->second) + ", again on line " +
                            std::to_string(line_no));
    }
    p.name = std::string(f[0]);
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
                          "not a number: '" + visible(v) + "' (point '" + p.name + "')");
      }
      if (!std::isfinite(x)) {
        return make_error(TeachErrorCode::kNotFinite, source, line_no, kColumns[i + 1],
                          "not a finite number: '" + visible(v) + "' (point '" + p.name + "')");
      }
      *dst[i] = x;
    }
    result.points.push_back(std::move(p));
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
      // A file may hold up to kMaxTeachPoints names: list a few, count the rest.
      constexpr std::size_t kListed = 20;
      std::string known;
      for (std::size_t k = 0; k < std::min(points.points.size(), kListed); ++k) {
        known += (known.empty() ? "" : ", ") + points.points[k].name;
      }
      if (points.points.size() > kListed) {
        known += " and " + std::to_string(points.points.size() - kListed) + " more";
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
  // The source tree's absolute path from the build (host_sim/CMakeLists.txt): __FILE__ would be
  // relative to the build tree when ccache rewrites paths under its base directory, and wrong
  // from any other working directory (the tests run in build/host/tests).
  return std::string(FFDRIVE_SOURCE_DIR) + "/host_sim/data/gate_points.csv";
}

}  // namespace ffdrive::sim
