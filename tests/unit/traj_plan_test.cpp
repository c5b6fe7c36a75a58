// Teach-point files and the whole-plan check (host_sim planner): the paper's gate path
// p3 → p7 → p8 → p5 planned and checked, and every kind of bad input refused with a message
// that names it; spreadsheet exports (byte-order mark, quotes) read, 100 000 rows in linear time.

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/kinematics.hpp"
#include "ffdrive/sim/planner.hpp"
#include "ffdrive/sim/teach_points.hpp"
#include "ffdrive/traj/diff_window.hpp"

namespace {

using ffdrive::JointVec;
using ffdrive::Vec3;
using ffdrive::sim::PlanError;
using ffdrive::sim::PlanOptions;
using ffdrive::sim::PlanResult;
using ffdrive::sim::TeachError;
using ffdrive::sim::TeachErrorCode;
using ffdrive::sim::TeachPoints;

std::string fixture(const std::string& name) {
  // From the source tree's data (an absolute path; __FILE__ may be relative to the build tree).
  const std::string data = ffdrive::sim::default_gate_points_file();  // SOURCE/host_sim/data/...
  return data.substr(0, data.find_last_of('/')) + "/../../tests/data/traj/" + name;
}

TeachPoints gate_points() {
  TeachPoints tp;
  const TeachError e =
      ffdrive::sim::load_teach_points(ffdrive::sim::default_gate_points_file(), tp);
  EXPECT_TRUE(e.ok()) << e.what();
  return tp;
}

std::string sci(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", x);
  return buf;
}

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

TEST(TrajTeachPoints, ShippedFileIsTable2) {
  const TeachPoints tp = gate_points();
  ASSERT_EQ(tp.points.size(), 4u);
  const auto* p7 = tp.find("p7");
  ASSERT_NE(p7, nullptr);
  EXPECT_EQ(p7->x_mm, 186.82);
  EXPECT_EQ(p7->y_mm, 187.9);
  EXPECT_EQ(p7->z_mm, 260.6);
  EXPECT_EQ(p7->alpha_deg, 79.76);
  EXPECT_EQ(p7->beta_deg, -33.61);
  EXPECT_EQ(p7->gamma_deg, 156.6);
  EXPECT_EQ(tp.find("p5")->y_mm, -49.44);
  EXPECT_EQ(tp.find("p3")->gamma_deg, 176.7);
  EXPECT_EQ(tp.find("p8")->z_mm, 258.47);
  EXPECT_EQ(ffdrive::sim::default_gate_path(), (std::vector<std::string>{"p3", "p7", "p8", "p5"}));
  EXPECT_EQ(ffdrive::sim::split_path(" p3, p7 ,p8,p5"), ffdrive::sim::default_gate_path());
}

struct BadFile {
  const char* file;
  TeachErrorCode code;
  int line;
  const char* field;
  const char* says;
};

TEST(TrajTeachPoints, BadRowsAreRefusedNamingFileLineAndField) {
  const BadFile cases[] = {
      {"bad_column_count.csv", TeachErrorCode::kColumnCount, 3, "gamma_deg", "found 6"},
      {"bad_number.csv", TeachErrorCode::kNotANumber, 5, "y_mm", "'18x7.9'"},
      {"nan_value.csv", TeachErrorCode::kNotFinite, 3, "alpha_deg", "NaN"},
      {"duplicate_name.csv", TeachErrorCode::kDuplicateName, 4, "name", "line 2"},
      {"bad_header.csv", TeachErrorCode::kBadHeader, 1, "", "expected the header"},
      {"no_points.csv", TeachErrorCode::kEmptyFile, 0, "", "no teach points"},
  };
  for (const BadFile& c : cases) {
    TeachPoints tp;
    tp.source = "untouched";
    const TeachError e = ffdrive::sim::load_teach_points(fixture(c.file), tp);
    EXPECT_EQ(e.code, c.code) << c.file << ": " << e.what();
    EXPECT_EQ(e.line, c.line) << c.file;
    EXPECT_EQ(e.field, c.field) << c.file;
    const std::string msg = e.what();
    EXPECT_TRUE(contains(msg, c.file)) << msg;
    EXPECT_TRUE(contains(msg, c.says)) << msg;
    if (c.line > 0) {
      EXPECT_TRUE(contains(msg, std::string(c.file) + ":" + std::to_string(c.line))) << msg;
    }
    EXPECT_EQ(tp.source, "untouched") << "output kept on refusal";
  }
  TeachPoints tp;
  const TeachError missing = ffdrive::sim::load_teach_points(fixture("no_such_file.csv"), tp);
  EXPECT_EQ(missing.code, TeachErrorCode::kCannotOpen);
  EXPECT_TRUE(contains(missing.what(), "no_such_file.csv"));
}

TEST(TrajTeachPoints, InlineEdgeCases) {
  TeachPoints tp;
  const std::string h = std::string(ffdrive::sim::kTeachPointsHeader) + "\r\n";
  // CRLF, padding, comments, a leading '+', blank lines: all fine.
  ASSERT_TRUE(ffdrive::sim::parse_teach_points(
                  "# taught 2026-12-01\r\n" + h + " a , +1.5, 2 ,3,4,5,6\r\n\r\nb,1e2,0,0,0,0,0",
                  "inline", tp)
                  .ok());
  ASSERT_EQ(tp.points.size(), 2u);
  EXPECT_EQ(tp.points[0].x_mm, 1.5);
  EXPECT_EQ(tp.points[1].x_mm, 100.0);
  EXPECT_EQ(tp.points[1].line, 5);
  struct Case {
    std::string row;
    TeachErrorCode code;
    std::string field;
  };
  const Case cases[] = {
      {"p,1,2,3,4,5,inf", TeachErrorCode::kNotFinite, "gamma_deg"},
      {"p,1,2,3,4,5,1e999", TeachErrorCode::kNotANumber, "gamma_deg"},
      {"p,1,,3,4,5,6", TeachErrorCode::kNotANumber, "y_mm"},
      {"p,1,2,3,4,5,6,7", TeachErrorCode::kColumnCount, ""},
      {",1,2,3,4,5,6", TeachErrorCode::kBadName, "name"},
      {"p 3,1,2,3,4,5,6", TeachErrorCode::kBadName, "name"},
      {"p,0x10,2,3,4,5,6", TeachErrorCode::kNotANumber, "x_mm"},
      {"p,+-1,2,3,4,5,6", TeachErrorCode::kNotANumber, "x_mm"},
  };
  for (const Case& c : cases) {
    TeachPoints t;
    const TeachError e = ffdrive::sim::parse_teach_points(h + c.row + "\n", "inline.csv", t);
    EXPECT_EQ(e.code, c.code) << c.row << " -> " << e.what();
    EXPECT_EQ(e.field, c.field) << c.row;
    EXPECT_EQ(e.line, 2) << c.row;
  }
}

TEST(TrajTeachPoints, UnknownNameInThePathIsNamed) {
  const TeachPoints tp = gate_points();
  std::vector<JointVec<double>> q;
  const PlanResult r = ffdrive::sim::plan_path(tp, {"p3", "p9", "p5"}, PlanOptions{}, q);
  EXPECT_EQ(r.error, PlanError::kBadPath);
  EXPECT_TRUE(contains(r.message, "'p9'")) << r.message;
  EXPECT_TRUE(contains(r.message, "path[1]")) << r.message;
  EXPECT_TRUE(contains(r.message, "gate_points.csv")) << r.message;
  EXPECT_TRUE(q.empty());
  EXPECT_EQ(ffdrive::sim::plan_path(tp, {}, PlanOptions{}, q).error, PlanError::kBadPath);
  EXPECT_EQ(ffdrive::sim::plan_path(tp, {"p3", "p3"}, PlanOptions{}, q).error,
            PlanError::kDegenerateMove);
}

// Two of Table 2's points as a plain file: what every spreadsheet spelling must read as.
const std::string kPlainGate = std::string(ffdrive::sim::kTeachPointsHeader) +
                               "\n"
                               "p3,264.31,285.5,-54.50,73.09,-8.18,176.7\n"
                               "p5,385.91,-49.44,-54.54,18.59,-8.17,176.7\n";

void expect_same_points(const TeachPoints& a, const TeachPoints& b) {
  ASSERT_EQ(a.points.size(), b.points.size());
  for (std::size_t i = 0; i < a.points.size(); ++i) {
    const auto& p = a.points[i];
    const auto& q = b.points[i];
    EXPECT_EQ(p.name, q.name) << i;
    EXPECT_EQ(p.x_mm, q.x_mm) << p.name;
    EXPECT_EQ(p.y_mm, q.y_mm) << p.name;
    EXPECT_EQ(p.z_mm, q.z_mm) << p.name;
    EXPECT_EQ(p.alpha_deg, q.alpha_deg) << p.name;
    EXPECT_EQ(p.beta_deg, q.beta_deg) << p.name;
    EXPECT_EQ(p.gamma_deg, q.gamma_deg) << p.name;
    EXPECT_EQ(p.line, q.line) << p.name;
  }
}

// Every byte of a message a terminal shows as itself (no byte-order mark, no no-break space).
bool all_printable_ascii(const std::string& s) {
  return std::all_of(s.begin(), s.end(), [](char c) {
    const auto b = static_cast<unsigned char>(c);
    return b >= 0x20 && b < 0x7F;
  });
}

// A sentinel `out`: a refusal must leave it exactly so.
TeachPoints untouched() {
  TeachPoints tp;
  tp.source = "untouched";
  tp.points.push_back({});
  tp.points.back().name = "keep";
  return tp;
}

void expect_untouched(const TeachPoints& tp) {
  EXPECT_EQ(tp.source, "untouched") << "output kept on refusal";
  ASSERT_EQ(tp.points.size(), 1u) << "output kept on refusal";
  EXPECT_EQ(tp.points[0].name, "keep");
}

TEST(TrajTeachPoints, Utf8ByteOrderMarkIsAccepted) {
  TeachPoints plain;
  ASSERT_TRUE(ffdrive::sim::parse_teach_points(kPlainGate, "plain.csv", plain).ok());
  ASSERT_EQ(plain.points.size(), 2u);
  TeachPoints bom;
  const TeachError e =
      ffdrive::sim::parse_teach_points("\xEF\xBB\xBF" + kPlainGate, "bom.csv", bom);
  ASSERT_TRUE(e.ok()) << e.what();
  expect_same_points(bom, plain);
  // Before a leading comment too (the mark belongs to the file, not to the header line).
  TeachPoints commented;
  ASSERT_TRUE(
      ffdrive::sim::parse_teach_points("\xEF\xBB\xBF# taught\n" + kPlainGate, "c.csv", commented)
          .ok());
  ASSERT_EQ(commented.points.size(), 2u);
  EXPECT_EQ(commented.points[0].line, 3);
  // A UTF-16 file is named as such instead of failing on its header.
  TeachPoints u16 = untouched();
  const TeachError e16 =
      ffdrive::sim::parse_teach_points(std::string("\xFF\xFEn\0a\0", 6), "u16.csv", u16);
  EXPECT_EQ(e16.code, TeachErrorCode::kBadHeader);
  EXPECT_TRUE(contains(e16.what(), "UTF-16")) << e16.what();
  EXPECT_TRUE(all_printable_ascii(e16.what())) << e16.what();
  expect_untouched(u16);
}

TEST(TrajTeachPoints, QuotedNamesAndNumbersAreAccepted) {
  TeachPoints plain;
  ASSERT_TRUE(ffdrive::sim::parse_teach_points(kPlainGate, "plain.csv", plain).ok());
  // As a spreadsheet saves it: byte-order mark, CRLF, the header and every field quoted; and as a
  // hand edit of it: quotes on some fields, spaces around and inside them.
  const std::string exported =
      "\xEF\xBB\xBF\"name\",\"x_mm\",\"y_mm\",\"z_mm\",\"alpha_deg\",\"beta_deg\",\"gamma_deg\"\r\n"
      "\"p3\",\"264.31\",\"285.5\",\"-54.50\",\"73.09\",\"-8.18\",\"176.7\"\r\n"
      " \"p5\" , 385.91,\" -49.44 \",-54.54 ,\"18.59\",  \"-8.17\"  ,176.7\r\n";
  TeachPoints quoted;
  const TeachError e = ffdrive::sim::parse_teach_points(exported, "export.csv", quoted);
  ASSERT_TRUE(e.ok()) << e.what();
  expect_same_points(quoted, plain);
  // A comma inside quotes is text (a decimal comma), so the row keeps its 7 columns and the
  // field is named; "" is an empty field.
  const std::string h = std::string(ffdrive::sim::kTeachPointsHeader) + "\n";
  struct Case {
    std::string row;
    TeachErrorCode code;
    std::string field;
    std::string says;
  };
  const Case cases[] = {
      {"p,\"264,31\",2,3,4,5,6", TeachErrorCode::kNotANumber, "x_mm", "'264,31'"},
      {"p,1,\"\",3,4,5,6", TeachErrorCode::kNotANumber, "y_mm", "''"},
      {"\"\",1,2,3,4,5,6", TeachErrorCode::kBadName, "name", "''"},
      {"\"p3\",1,2,3,4,5,6\n\"p3\",1,2,3,4,5,6", TeachErrorCode::kDuplicateName, "name", "p3"},
  };
  for (const Case& c : cases) {
    TeachPoints t = untouched();
    const TeachError ce = ffdrive::sim::parse_teach_points(h + c.row + "\n", "inline.csv", t);
    EXPECT_EQ(ce.code, c.code) << c.row << " -> " << ce.what();
    EXPECT_EQ(ce.field, c.field) << c.row;
    EXPECT_TRUE(contains(ce.what(), c.says)) << ce.what();
    expect_untouched(t);
  }
  // Quoted and unquoted spellings of one name are one name.
  TeachPoints t = untouched();
  const TeachError dup =
      ffdrive::sim::parse_teach_points(h + "p3,1,2,3,4,5,6\n\"p3\",1,2,3,4,5,6\n", "d.csv", t);
  EXPECT_EQ(dup.code, TeachErrorCode::kDuplicateName) << dup.what();
  expect_untouched(t);
}

TEST(TrajTeachPoints, UnbalancedQuoteIsRefused) {
  const std::string h = std::string(ffdrive::sim::kTeachPointsHeader) + "\n";
  struct Case {
    std::string row;
    std::string field;
    std::string says;
  };
  const Case cases[] = {
      {"\"p3,1,2,3,4,5,6", "name", "no closing quote"},
      {"p3\",1,2,3,4,5,6", "name", "a quote inside"},
      {"p\"3,1,2,3,4,5,6", "name", "a quote inside"},
      {"p3,\"1.5,2,3,4,5,6", "x_mm", "no closing quote"},
      {"p3,\"1.5\"0,2,3,4,5,6", "x_mm", "text after the closing quote"},
      {"p3,1,2,3,4,5,\"6", "gamma_deg", "no closing quote"},
      {"p3,1,2,3,4,5,6\"", "gamma_deg", "a quote inside"},
  };
  for (const Case& c : cases) {
    TeachPoints t = untouched();
    const TeachError e = ffdrive::sim::parse_teach_points(h + c.row + "\r\n", "inline.csv", t);
    EXPECT_EQ(e.code, TeachErrorCode::kBadQuote) << c.row << " -> " << e.what();
    EXPECT_EQ(e.field, c.field) << c.row;
    EXPECT_EQ(e.line, 2) << c.row;
    const std::string msg = e.what();
    EXPECT_TRUE(contains(msg, "inline.csv:2: field '" + c.field + "': unbalanced quote")) << msg;
    EXPECT_TRUE(contains(msg, c.says)) << msg;
    expect_untouched(t);
  }
}

TEST(TrajTeachPoints, HeaderMismatchShowsInvisibleBytes) {
  const std::string rows = "p3,1,2,3,4,5,6\n";
  struct Case {
    std::string header;  // as the file has it
    std::string shown;   // what the message must show of it
  };
  const Case cases[] = {
      // A second byte-order mark (a file saved twice): the first is dropped, the second shown.
      {"\xEF\xBB\xBF\xEF\xBB\xBF" + std::string(ffdrive::sim::kTeachPointsHeader),
       "found '\\xEF\\xBB\\xBFname,x_mm,"},
      // A no-break space after a column name, as a word processor types it.
      {"name,x_mm\xC2\xA0,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg",
       "column 2 is 'x_mm\\xC2\\xA0', expected 'x_mm'"},
      // A zero-width space before a column, and a control byte.
      {"name,x_mm,\xE2\x80\x8By_mm,z_mm,alpha_deg,beta_deg,gamma_deg\x01",
       "found 'name,x_mm,\\xE2\\x80\\x8By_mm,z_mm,alpha_deg,beta_deg,gamma_deg\\x01'"},
      // A backslash is escaped too, so "\xC2" typed in the file cannot pass for the byte.
      {"name,x_mm\\xC2,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg", "x_mm\\x5CxC2"},
  };
  for (const Case& c : cases) {
    TeachPoints t = untouched();
    const TeachError e = ffdrive::sim::parse_teach_points(c.header + "\n" + rows, "h.csv", t);
    EXPECT_EQ(e.code, TeachErrorCode::kBadHeader) << e.what();
    EXPECT_EQ(e.line, 1);
    const std::string msg = e.what();
    EXPECT_TRUE(contains(
        msg, "expected the header '" + std::string(ffdrive::sim::kTeachPointsHeader) + "'"))
        << msg;
    EXPECT_TRUE(contains(msg, c.shown)) << msg;
    EXPECT_TRUE(all_printable_ascii(msg)) << msg;
    // The found header never prints as the expected one.
    EXPECT_FALSE(contains(msg, "found '" + std::string(ffdrive::sim::kTeachPointsHeader) + "'"))
        << msg;
    expect_untouched(t);
  }
}

// n rows p0 .. p(n-1), all distinct, as a file of the given rows would hold them.
std::string many_rows(std::size_t n) {
  std::string s = std::string(ffdrive::sim::kTeachPointsHeader) + "\n";
  s.reserve(n * 64);
  char row[128];
  for (std::size_t i = 0; i < n; ++i) {
    const double k = static_cast<double>(i % 1000);
    std::snprintf(row, sizeof row, "p%zu,%.3f,%.3f,%.2f,%.2f,%.2f,%.1f\n", i, 200.0 + 0.1 * k,
                  -100.0 + 0.2 * k, 50.0 + 0.05 * k, 0.01 * k, -0.02 * k, 170.0 + 0.001 * k);
    s += row;
  }
  return s;
}

std::string write_temp(const std::string& name, const std::string& text) {
  const std::string path = testing::TempDir() + name;
  std::ofstream(path, std::ios::binary) << text;
  return path;
}

TEST(TrajTeachPoints, HundredThousandRowsLoadInLinearTime) {
  const std::size_t n = ffdrive::sim::kMaxTeachPoints;
  ASSERT_EQ(n, 100000u);
  const std::string text = many_rows(n);
  const std::string path = write_temp("ffdrive_teach_100k.csv", text);
  TeachPoints tp;
  // Wall time, and the process's CPU time, which other jobs on the machine do not inflate.
  const auto t0 = std::chrono::steady_clock::now();
  const std::clock_t c0 = std::clock();
  const TeachError e = ffdrive::sim::load_teach_points(path, tp);
  const double cpu_s = static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
  const double load_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("[ timing   ] load_teach_points, %zu rows (%zu bytes): %.1f ms wall, %.1f ms CPU\n",
              n, text.size(), 1e3 * load_s, 1e3 * cpu_s);
  std::remove(path.c_str());
  ASSERT_TRUE(e.ok()) << e.what();
  ASSERT_EQ(tp.points.size(), n);
  EXPECT_EQ(tp.points.back().name, "p99999");
  EXPECT_EQ(tp.points.back().line, 100001);
  EXPECT_EQ(tp.points.back().x_mm, 299.9);  // written as 299.900
  // A guard against the quadratic duplicate check (86 s for these rows), not a benchmark.
  EXPECT_LT(load_s, 2.0);

  // The same rows with the last one renamed to the first: found, both lines named.
  std::string dup = text;
  const std::size_t last = dup.rfind("\np99999,");
  ASSERT_NE(last, std::string::npos);
  dup.replace(last + 1, 6, "p0");
  TeachPoints t = untouched();
  const auto t1 = std::chrono::steady_clock::now();
  const TeachError d = ffdrive::sim::parse_teach_points(dup, "dup.csv", t);
  const double dup_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  EXPECT_EQ(d.code, TeachErrorCode::kDuplicateName) << d.what();
  EXPECT_EQ(d.line, 100001);
  EXPECT_EQ(d.field, "name");
  const std::string msg = d.what();
  EXPECT_TRUE(contains(msg, "dup.csv:100001: field 'name': duplicate point 'p0'")) << msg;
  EXPECT_TRUE(contains(msg, "first defined on line 2, again on line 100001")) << msg;
  EXPECT_LT(dup_s, 2.0);
  expect_untouched(t);

  // An unknown path name lists a few of the 100 000 names, not all of them.
  const TeachError u = ffdrive::sim::check_path_names(tp, {"p0", "nowhere"});
  EXPECT_EQ(u.code, TeachErrorCode::kUnknownName);
  EXPECT_TRUE(contains(u.message, "unknown point 'nowhere' (the file defines p0, p1,"))
      << u.message;
  EXPECT_TRUE(contains(u.message, "p19 and 99980 more)")) << u.message;
  EXPECT_LT(u.message.size(), 400u);
}

TEST(TrajTeachPoints, MoreThanTheLimitIsRefused) {
  const std::string text = many_rows(ffdrive::sim::kMaxTeachPoints + 1);
  const std::string path = write_temp("ffdrive_teach_100001.csv", text);
  TeachPoints t = untouched();
  const TeachError e = ffdrive::sim::load_teach_points(path, t);
  std::remove(path.c_str());
  EXPECT_EQ(e.code, TeachErrorCode::kTooManyRows) << e.what();
  EXPECT_EQ(e.line, 100002);  // the header is line 1
  const std::string msg = e.what();
  EXPECT_TRUE(contains(msg, "ffdrive_teach_100001.csv:100002: more than 100000 points")) << msg;
  expect_untouched(t);
  // The limit counts points, not lines: comments and blank lines are free.
  TeachPoints ok;
  const TeachError c = ffdrive::sim::parse_teach_points(
      "# many\n\n" + many_rows(ffdrive::sim::kMaxTeachPoints) + "\n# end\n", "c.csv", ok);
  EXPECT_TRUE(c.ok()) << c.what();
  EXPECT_EQ(ok.points.size(), ffdrive::sim::kMaxTeachPoints);
}

// The joint queue of the gate path, planned once for the tests below.
struct Gate {
  PlanResult r;
  std::vector<JointVec<double>> q;
};
const Gate& gate() {
  static const Gate g = [] {
    Gate x;
    x.r = ffdrive::sim::plan_path(gate_points(), ffdrive::sim::default_gate_path(), PlanOptions{},
                                  x.q);
    return x;
  }();
  return g;
}

TEST(TrajGatePlan, PlannedAndChecked) {
  const Gate& g = gate();
  ASSERT_TRUE(g.r.ok()) << g.r.message;
  ASSERT_EQ(g.q.size(), g.r.stats.ticks);
  ASSERT_EQ(g.r.stats.move_ticks.size(), 3u);
  const auto& st = g.r.stats;
  RecordProperty("gate_duration_s", std::to_string(st.duration_s));
  RecordProperty("gate_ticks", static_cast<int>(st.ticks));
  for (int j = 0; j < 6; ++j) {
    RecordProperty("J" + std::to_string(j + 1) + "_peak_qd_rad_s",
                   std::to_string(st.peak_qd_rad_s(j)));
    RecordProperty("J" + std::to_string(j + 1) + "_peak_qdd_rad_s2",
                   std::to_string(st.peak_qdd_rad_s2(j)));
  }
  const auto& d = ffdrive::robot::nominal();
  for (int j = 0; j < 6; ++j) {
    EXPECT_LE(st.peak_qd_rad_s(j), d.qd_max_rad_s(j)) << "J" << j + 1;
    EXPECT_LE(st.peak_qdd_rad_s2(j), d.qdd_max_rad_s2(j)) << "J" << j + 1;
    EXPECT_GT(st.peak_qd_rad_s(j), 0.1) << "every joint moves on the gate path";
  }
  EXPECT_NEAR(st.peak_path_speed_m_s, 1.5, 1e-12) << "all three segments reach v_max";
}

TEST(TrajGatePlan, ToolStaysOnTheStraightSegmentsAtEveryTick) {
  const Gate& g = gate();
  ASSERT_TRUE(g.r.ok()) << g.r.message;
  const TeachPoints tp = gate_points();
  const auto path = ffdrive::sim::default_gate_path();
  std::vector<Vec3<double>> corners;
  for (const auto& n : path) {
    corners.push_back(ffdrive::sim::teach_point_pose(*tp.find(n)).p);
  }
  const auto& d = ffdrive::robot::nominal();
  const auto& st = g.r.stats;
  double worst = 0.0;
  for (std::size_t k = 0; k < g.q.size(); ++k) {
    std::size_t m = 0;
    while (m + 1 < st.move_first_tick.size() && k >= st.move_first_tick[m + 1]) {
      ++m;
    }
    const Vec3<double> a = corners[m], b = corners[m + 1];
    const Vec3<double> p = ffdrive::robot::forward_kinematics(d, g.q[k]).p;
    const double t = std::clamp((p - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
    const double dist = (p - (a + t * (b - a))).norm();
    worst = std::max(worst, dist);
    ASSERT_LE(dist, 1e-6) << "tick " << k;
  }
  RecordProperty("max_path_error_m", sci(worst));
  // Every teach point is reached exactly on a tick, and the path starts on p3.
  EXPECT_LT((ffdrive::robot::forward_kinematics(d, g.q.front()).p - corners[0]).norm(), 1e-12);
  for (std::size_t m = 0; m < 3; ++m) {
    const std::size_t k = st.move_first_tick[m] + st.move_ticks[m] - 1;
    const auto fk = ffdrive::robot::forward_kinematics(d, g.q[k]);
    EXPECT_LT((fk.p - corners[m + 1]).norm(), 1e-12) << path[m + 1];
    EXPECT_LT((fk.R - ffdrive::sim::teach_point_pose(*tp.find(path[m + 1])).R).norm(), 1e-12);
  }
}

TEST(TrajGatePlan, JointStepsWithinQdMaxTimesT) {
  const Gate& g = gate();
  ASSERT_TRUE(g.r.ok()) << g.r.message;
  const auto& d = ffdrive::robot::nominal();
  for (std::size_t k = 1; k < g.q.size(); ++k) {
    for (int j = 0; j < 6; ++j) {
      ASSERT_LE(std::abs(g.q[k](j) - g.q[k - 1](j)), d.qd_max_rad_s(j) * 1e-3)
          << "tick " << k << " J" << j + 1;
    }
    ASSERT_TRUE(
        ((g.q[k].array() >= d.q_min_rad.array()) && (g.q[k].array() <= d.q_max_rad.array())).all())
        << "tick " << k << " inside Table 1";
  }
}

TEST(TrajGatePlan, MoveDurationsAreTheMinimumTime) {
  // Each gate segment is long enough to reach v_max and a_max (> 75 mm), where the minimum time
  // of the seven-segment profile is L/v + v/a + a/j.
  const Gate& g = gate();
  ASSERT_TRUE(g.r.ok()) << g.r.message;
  const TeachPoints tp = gate_points();
  const auto path = ffdrive::sim::default_gate_path();
  double total = 0.0;
  for (std::size_t m = 0; m < 3; ++m) {
    const double L = (ffdrive::sim::teach_point_pose(*tp.find(path[m + 1])).p -
                      ffdrive::sim::teach_point_pose(*tp.find(path[m])).p)
                         .norm();
    const double expect = L / 1.5 + 1.5 / 50.0 + 50.0 / 2500.0;
    EXPECT_NEAR(g.r.stats.move_duration_s[m], expect, 1e-6) << path[m] << "->" << path[m + 1];
    EXPECT_EQ(g.r.stats.move_ticks[m], static_cast<std::uint32_t>(std::ceil(expect / 1e-3)));
    total += expect;
  }
  EXPECT_NEAR(g.r.stats.duration_s, total, 1e-6);
}

TEST(TrajGatePlan, UnreachablePointIsNamed) {
  TeachPoints tp;
  ASSERT_TRUE(ffdrive::sim::load_teach_points(fixture("unreachable_point.csv"), tp).ok());
  std::vector<JointVec<double>> q;
  const PlanResult r = ffdrive::sim::plan_path(tp, {"p3", "far"}, PlanOptions{}, q);
  EXPECT_EQ(r.error, PlanError::kUnreachable) << r.message;
  EXPECT_EQ(r.point, "far");
  EXPECT_TRUE(contains(r.message, "unreachable_point.csv:3")) << r.message;
  EXPECT_TRUE(contains(r.message, "'far'")) << r.message;
  EXPECT_TRUE(q.empty());
}

TEST(TrajGatePlan, SegmentThroughTheShoulderAxisIsRefusedAtItsTick) {
  // Both ends reachable; the straight line between them crosses the J1 axis, where J1 would
  // have to turn 180° at once: the check must stop it and name the tick, segment and joint.
  TeachPoints tp;
  ASSERT_TRUE(ffdrive::sim::load_teach_points(fixture("through_shoulder_axis.csv"), tp).ok());
  std::vector<JointVec<double>> q;
  const PlanResult r = ffdrive::sim::plan_path(tp, {"a", "b"}, PlanOptions{}, q);
  ASSERT_FALSE(r.ok());
  // Close to the axis the elbow would have to fold beyond J3's +40° (Table 1): no solution.
  EXPECT_TRUE(r.error == PlanError::kOutOfJointRange || r.error == PlanError::kSingular ||
              r.error == PlanError::kJointStep)
      << r.message;
  EXPECT_GT(r.tick, 0);
  EXPECT_EQ(r.segment, 0);
  EXPECT_TRUE(contains(r.message, "segment 1/1 a->b")) << r.message;
  EXPECT_TRUE(contains(r.message, "tick " + std::to_string(r.tick))) << r.message;
  RecordProperty("message", r.message);
  EXPECT_TRUE(q.empty());
}

TEST(TrajGatePlan, IkBranchFlipIsRefused) {
  // w1 is q = (10, 10, 130, 170, 60, 20)°, w2 the pose of J4 = 200°: on the straight line J4
  // leaves Table 1 at 185° and the nearest remaining solution is another branch.
  TeachPoints tp;
  ASSERT_TRUE(ffdrive::sim::load_teach_points(fixture("wrist_branch_flip.csv"), tp).ok());
  PlanOptions o;
  o.v_max_m_s = 0.5;  // slow enough that no joint is too fast before the flip
  o.q_seed_rad << 10.0, 10.0, 130.0, 170.0, 60.0, 20.0;
  o.q_seed_rad *= 3.14159265358979323846 / 180.0;
  std::vector<JointVec<double>> q;
  const PlanResult r = ffdrive::sim::plan_path(tp, {"w1", "w2"}, o, q);
  ASSERT_EQ(r.error, PlanError::kJointStep) << r.message;
  EXPECT_GT(r.value, 1.0) << "a jump of a large fraction of a turn";
  EXPECT_EQ(r.limit, ffdrive::robot::nominal().qd_max_rad_s(r.joint) * 1e-3);
  EXPECT_TRUE(contains(r.message, "branch flip")) << r.message;
  EXPECT_TRUE(contains(r.message, "segment 1/1 w1->w2")) << r.message;
  EXPECT_TRUE(contains(r.message, "joint J" + std::to_string(r.joint + 1))) << r.message;
  RecordProperty("message", r.message);
}

TEST(TrajGatePlan, LimitViolationNamesJointAndLimit) {
  // The same gate at 3× the speed and 4x the acceleration: beyond the drives.
  PlanOptions fast;
  fast.v_max_m_s = 4.5;
  fast.a_max_m_s2 = 200.0;
  std::vector<JointVec<double>> q;
  const PlanResult r =
      ffdrive::sim::plan_path(gate_points(), ffdrive::sim::default_gate_path(), fast, q);
  ASSERT_TRUE(r.error == PlanError::kJointVelocity || r.error == PlanError::kJointAcceleration)
      << r.message;
  ASSERT_GE(r.joint, 0);
  const auto& d = ffdrive::robot::nominal();
  const double lim =
      r.error == PlanError::kJointVelocity ? d.qd_max_rad_s(r.joint) : d.qdd_max_rad_s2(r.joint);
  EXPECT_EQ(r.limit, lim);
  EXPECT_GT(r.value, r.limit);
  EXPECT_TRUE(contains(r.message, "joint J" + std::to_string(r.joint + 1))) << r.message;
  EXPECT_TRUE(contains(r.message, "exceeds")) << r.message;
  EXPECT_TRUE(contains(r.message, "tick ")) << r.message;
  EXPECT_TRUE(contains(r.message, "->")) << r.message;
  RecordProperty("message", r.message);
  EXPECT_TRUE(q.empty());
  // A slower plan with a much lower acceleration limit on the robot is refused on q̈.
  ffdrive::robot::Description weak = d;
  weak.qdd_max_rad_s2 = JointVec<double>::Constant(50.0);
  PlanOptions o;
  o.robot = &weak;
  const PlanResult ra =
      ffdrive::sim::plan_path(gate_points(), ffdrive::sim::default_gate_path(), o, q);
  EXPECT_EQ(ra.error, PlanError::kJointAcceleration) << ra.message;
  EXPECT_TRUE(contains(ra.message, "qdd_max 50.0")) << ra.message;
}

TEST(TrajGatePlan, BadOptionsAreRefused) {
  PlanOptions o;
  o.a_max_m_s2 = 0.0;
  std::vector<JointVec<double>> q;
  EXPECT_EQ(ffdrive::sim::plan_path(gate_points(), ffdrive::sim::default_gate_path(), o, q).error,
            PlanError::kBadLimits);
  o = PlanOptions{};
  o.v_max_m_s = std::nan("");
  EXPECT_EQ(ffdrive::sim::plan_path(gate_points(), ffdrive::sim::default_gate_path(), o, q).error,
            PlanError::kBadLimits);
}

}  // namespace

namespace {

TEST(TrajGatePlan, GateQueueStreamsThroughTheRingFromAnotherThread) {
  // The producer (another thread, as the planner or CAN receiver would be) pushes the gate's
  // joint queue into a small ring; the consumer runs the window as the tick does. The points
  // and derivatives that come out must be exactly those of a single-threaded run: nothing
  // lost, duplicated or reordered, starvation only delays.
  const Gate& g = gate();
  ASSERT_TRUE(g.r.ok()) << g.r.message;
  std::vector<ffdrive::traj::QueuedPoint> pts;
  for (std::size_t k = 0; k < g.q.size(); ++k) {
    ffdrive::traj::QueuedPoint p;
    ASSERT_EQ(ffdrive::traj::rad_to_q28(g.q[k], p.q_q28), ffdrive::traj::AngleStatus::kOk);
    p.last = k + 1 == g.q.size();
    pts.push_back(p);
  }
  using Out = ffdrive::traj::DiffOutput<double>;
  std::vector<Out> reference;
  {
    ffdrive::traj::DiffWindow<double> w(1e-3);
    Out o;
    for (const auto& p : pts) {
      if (w.step(&p, o) == ffdrive::traj::WindowStatus::kOk) {
        reference.push_back(o);
      }
    }
    while (w.step(nullptr, o) == ffdrive::traj::WindowStatus::kOk) {
      reference.push_back(o);
    }
  }
  ASSERT_EQ(reference.size(), pts.size());
  auto ring = std::make_unique<ffdrive::traj::SpscRing<ffdrive::traj::QueuedPoint, 8>>();
  std::thread producer([&] {
    for (const auto& p : pts) {
      while (ring->push(p) != ffdrive::traj::RingStatus::kOk) {
        std::this_thread::yield();
      }
    }
  });
  ffdrive::traj::DiffWindow<double> w(1e-3);
  std::vector<Out> streamed;
  std::size_t starved = 0;
  while (streamed.size() < pts.size()) {
    Out o;
    const ffdrive::traj::WindowStatus st = w.tick(*ring, o);
    if (st == ffdrive::traj::WindowStatus::kOk) {
      streamed.push_back(o);
    } else if (st == ffdrive::traj::WindowStatus::kStarved ||
               st == ffdrive::traj::WindowStatus::kIdle) {
      ++starved;
      std::this_thread::yield();
    }
    ASSERT_NE(st, ffdrive::traj::WindowStatus::kInputWhileDraining);
  }
  producer.join();
  for (std::size_t k = 0; k < pts.size(); ++k) {
    ASSERT_EQ(streamed[k].index, k);
    ASSERT_EQ(streamed[k].q_q28, reference[k].q_q28) << k;
    ASSERT_EQ(streamed[k].qd_rad_s, reference[k].qd_rad_s) << k;
    ASSERT_EQ(streamed[k].qdd_rad_s2, reference[k].qdd_rad_s2) << k;
    ASSERT_EQ(streamed[k].rule, reference[k].rule) << k;
  }
  RecordProperty("consumer_ticks_without_input", static_cast<int>(starved));
}

TEST(TrajGatePlan, TickSideAllocatesNothing) {
  // The window and the ring on the tick path never touch the heap (Eigen's run-time check).
  const Gate& g = gate();
  ASSERT_TRUE(g.r.ok()) << g.r.message;
  auto ring = std::make_unique<ffdrive::traj::SpscRing<ffdrive::traj::QueuedPoint, 1024>>();
  for (std::size_t k = 0; k < g.q.size() && k < 1000; ++k) {
    ffdrive::traj::QueuedPoint p;
    ASSERT_EQ(ffdrive::traj::rad_to_q28(g.q[k], p.q_q28), ffdrive::traj::AngleStatus::kOk);
    p.last = k + 1 == g.q.size();
    ASSERT_EQ(ring->push(p), ffdrive::traj::RingStatus::kOk);
  }
  ffdrive::traj::DiffWindow<float> w(1e-3f);
  ffdrive::traj::DiffOutput<float> o;
  int ok = 0;
  Eigen::internal::set_is_malloc_allowed(false);
  for (std::size_t k = 0; k < g.q.size() + 2; ++k) {
    ok += w.tick(*ring, o) == ffdrive::traj::WindowStatus::kOk ? 1 : 0;
  }
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(ok, static_cast<int>(g.q.size()));
}

}  // namespace
