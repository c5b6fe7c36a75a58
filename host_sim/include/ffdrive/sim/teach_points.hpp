#pragma once
// Teach points (host side): the paper's Table 2 and any user set, read from CSV.
//
//   name,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg
//   p3,264.31,285.5,-54.50,73.09,-8.18,176.7
//
// Position of the tool centre in the base frame 0 (mm), orientation as Table 2's Euler angles
// (degrees, R = Rz(alpha) Ry(beta) Rx(gamma), robot/ik.hpp). Accepted as spreadsheets write it:
// a UTF-8 byte-order mark at the start, CRLF line ends, fields padded with spaces, fields (the
// header's too) in double quotes ("p3","264.31"; a doubled "" inside is a quote). Blank lines
// and lines starting with '#' are skipped. At most kMaxTeachPoints (100 000) points per file:
// a bound on memory and time (100 000 rows, 4.6 MB, load in about 0.3 s; docs/trajectory.md).
// Every refusal names the file, the line and the field: a wrong column count, a field that is
// not a finite number, an unbalanced quote, an empty, malformed or duplicate name (both lines
// named), a wrong header (invisible bytes shown as \xNN), an empty file, more than
// kMaxTeachPoints points, a UTF-16 file; a path naming a point the file does not define.

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

#include "ffdrive/robot/kinematics.hpp"

namespace ffdrive::sim {

struct TeachPoint {
  std::string name;
  double x_mm = 0.0, y_mm = 0.0, z_mm = 0.0;
  double alpha_deg = 0.0, beta_deg = 0.0, gamma_deg = 0.0;
  int line = 0;  // line in the source file (1-based), for messages
};

struct TeachPoints {
  std::string source;  // file name (or label) the points came from, for messages
  std::vector<TeachPoint> points;

  const TeachPoint* find(std::string_view name) const;
};

// The tool pose of a teach point in SI (m, rotation matrix), Table 2's convention.
robot::Pose<double> teach_point_pose(const TeachPoint& p);

enum class TeachErrorCode {
  kOk,
  kCannotOpen,
  kEmptyFile,
  kBadHeader,
  kColumnCount,
  kNotANumber,
  kNotFinite,
  kBadName,
  kDuplicateName,
  kUnknownName,
  kEmptyPath,
  kBadQuote,     // a field with an unbalanced quote
  kTooManyRows,  // more than kMaxTeachPoints points
};

struct TeachError {
  TeachErrorCode code = TeachErrorCode::kOk;
  std::string file;
  int line = 0;       // 0 when the error is not on a line (e.g. a path entry)
  std::string field;  // column name, or "path[i]"
  std::string message;

  bool ok() const { return code == TeachErrorCode::kOk; }
  // "file:line: field 'x_mm': not a number: 'abc'"
  std::string what() const;
};

// The exact header line the reader expects.
inline constexpr std::string_view kTeachPointsHeader =
    "name,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg";

// The most points one file may define; one more is refused with kTooManyRows.
inline constexpr std::size_t kMaxTeachPoints = 100000;

// Reads a teach-point file; `out` is replaced only on success.
TeachError load_teach_points(const std::string& path, TeachPoints& out);
// Same, from text already in memory; `source` names it in messages.
TeachError parse_teach_points(std::string_view text, const std::string& source, TeachPoints& out);

// Checks that every name of `path` exists in `points` (and that the path is not empty).
TeachError check_path_names(const TeachPoints& points, const std::vector<std::string>& path);
// "p3,p7,p8,p5" -> {"p3","p7","p8","p5"} (spaces around names ignored).
std::vector<std::string> split_path(std::string_view list);

// The paper's gate path and the shipped Table 2 file (host_sim/data/gate_points.csv, located
// from this source file's directory at build time).
std::vector<std::string> default_gate_path();
std::string default_gate_points_file();

}  // namespace ffdrive::sim
