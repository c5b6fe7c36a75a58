// Teach-point files and the whole-plan check (host_sim planner): the paper's gate path
// p3 → p7 → p8 → p5 planned and checked, and every kind of bad input refused with a message
// that names it.

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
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
  std::string here = __FILE__;  // tests/unit/traj_plan_test.cpp
  here = here.substr(0, here.find_last_of('/'));
  return here + "/../data/traj/" + name;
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
