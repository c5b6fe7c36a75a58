// Host-side planner and whole-plan check (see planner.hpp).

#include "ffdrive/sim/planner.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include "ffdrive/robot/ik.hpp"
#include "ffdrive/robot/kinematics.hpp"
#include "ffdrive/traj/angle_q28.hpp"
#include "ffdrive/traj/diff_window.hpp"
#include "ffdrive/traj/path.hpp"

namespace ffdrive::sim {

namespace {

// Moves per plan: a teach path is a handful of points; 64 keeps the plan object small.
constexpr std::size_t kMaxMoves = 64;
using Plan = traj::PathPlan<double, kMaxMoves>;

// IK solutions are accepted this far outside Table 1 (the IK's own slack is 1e-10 rad).
constexpr double kRangeSlack_rad = 1e-9;

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

std::string joint_name(int j) {
  return "J" + std::to_string(j + 1);
}

bool positive_finite(double x) {
  return std::isfinite(x) && x > 0.0;
}

struct Context {
  const TeachPoints& points;
  const std::vector<std::string>& path;
  const PlanOptions& opt;
  PlanResult& r;

  std::string segment_name(int move) const {
    return path[static_cast<std::size_t>(move)] + "->" + path[static_cast<std::size_t>(move) + 1];
  }
  // Time of a tick: earlier moves' full durations plus this move's clamped local time.
  double tick_time_s(std::int64_t tick, int move) const {
    const PlanStats& st = r.stats;
    if (move < 0 || static_cast<std::size_t>(move) >= st.move_first_tick.size()) {
      return 0.0;
    }
    double t = 0.0;
    for (int i = 0; i < move; ++i) {
      t += st.move_duration_s[static_cast<std::size_t>(i)];
    }
    const std::size_t m = static_cast<std::size_t>(move);
    const double local = static_cast<double>(tick - st.move_first_tick[m] + 1) * opt.period_s;
    return t + std::min(local, st.move_duration_s[m]);
  }
  // "gate_points.csv: tick 412 (t = 0.412 s) on segment 2/3 p7->p8: "
  std::string where(std::int64_t tick, int move) const {
    std::string s = points.source + ": tick " + std::to_string(tick) +
                    " (t = " + fmt("%.4f", tick_time_s(tick, move)) + " s)";
    if (move >= 0 && path.size() >= 2) {
      s += " on segment " + std::to_string(move + 1) + "/" + std::to_string(path.size() - 1) + " " +
           segment_name(move);
    }
    return s + ": ";
  }
  PlanResult& fail(PlanError e, std::int64_t tick, int move, int joint, double value, double limit,
                   const std::string& what) {
    r.error = e;
    r.tick = tick;
    r.segment = move;
    r.point = move >= 0 && path.size() >= 2 ? segment_name(move) : std::string();
    r.joint = joint;
    r.value = value;
    r.limit = limit;
    r.message = where(tick, move) + what;
    return r;
  }
};

PlanError ik_error(robot::IkStatus s) {
  switch (s) {
    case robot::IkStatus::kOk:
      return PlanError::kOk;
    case robot::IkStatus::kUnreachable:
      return PlanError::kUnreachable;
    case robot::IkStatus::kSingular:
      return PlanError::kSingular;
    case robot::IkStatus::kOutOfLimits:
      return PlanError::kOutOfJointRange;
  }
  return PlanError::kUnreachable;
}

const char* ik_text(robot::IkStatus s) {
  switch (s) {
    case robot::IkStatus::kOk:
      return "ok";
    case robot::IkStatus::kUnreachable:
      return "unreachable (outside the workspace)";
    case robot::IkStatus::kSingular:
      return "IK singular (shoulder, elbow or wrist singularity)";
    case robot::IkStatus::kOutOfLimits:
      return "no IK solution inside the Table 1 joint ranges";
  }
  return "?";
}

double distance_to_segment(const Vec3<double>& p, const Vec3<double>& a, const Vec3<double>& b) {
  const Vec3<double> ab = b - a;
  const double l2 = ab.squaredNorm();
  double t = l2 > 0.0 ? (p - a).dot(ab) / l2 : 0.0;
  t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
  return (p - (a + t * ab)).norm();
}

double rotation_angle_between(const Mat3<double>& a, const Mat3<double>& b) {
  // ‖A − B‖_F = 2√2·sin(θ/2) for rotations A, B.
  const double x = (a - b).norm() / (2.0 * std::sqrt(2.0));
  return 2.0 * std::asin(x > 1.0 ? 1.0 : x);
}

}  // namespace

const char* to_string(PlanError e) {
  switch (e) {
    case PlanError::kOk:
      return "ok";
    case PlanError::kBadPath:
      return "bad path";
    case PlanError::kBadLimits:
      return "bad limits";
    case PlanError::kTooManyMoves:
      return "too many moves";
    case PlanError::kDegenerateMove:
      return "degenerate move";
    case PlanError::kUnreachable:
      return "unreachable";
    case PlanError::kSingular:
      return "singular";
    case PlanError::kOutOfJointRange:
      return "out of joint range";
    case PlanError::kAngleRange:
      return "angle out of Q3.28 range";
    case PlanError::kJointStep:
      return "joint step (branch flip)";
    case PlanError::kJointVelocity:
      return "joint velocity";
    case PlanError::kJointAcceleration:
      return "joint acceleration";
    case PlanError::kPathDeviation:
      return "path deviation";
  }
  return "?";
}

PlanResult plan_path(const TeachPoints& points, const std::vector<std::string>& path,
                     const PlanOptions& opt, std::vector<JointVec<double>>& q_out) {
  q_out.clear();
  PlanResult r;
  Context cx{points, path, opt, r};
  const robot::Description& d = opt.robot != nullptr ? *opt.robot : robot::nominal();
  PlanStats& st = r.stats;

  if (!positive_finite(opt.v_max_m_s) || !positive_finite(opt.a_max_m_s2) ||
      !positive_finite(opt.jerk_ratio_per_s) || !positive_finite(opt.period_s) ||
      !(std::isfinite(opt.rotation_radius_m) && opt.rotation_radius_m >= 0.0) ||
      !positive_finite(opt.path_tolerance_m)) {
    r.error = PlanError::kBadLimits;
    r.message =
        "plan options: v_max, a_max, jerk ratio, period and path tolerance must be "
        "positive and finite, the rotation radius non-negative";
    return r;
  }
  if (const TeachError te = check_path_names(points, path); !te.ok()) {
    r.error = PlanError::kBadPath;
    r.message = te.what();
    return r;
  }

  // 1. Every teach point on its own: reachable and inside Table 1 (names the point).
  std::vector<robot::Pose<double>> poses;
  {
    JointVec<double> q_near = opt.q_seed_rad;
    for (const std::string& name : path) {
      const TeachPoint& tp = *points.find(name);
      poses.push_back(teach_point_pose(tp));
      JointVec<double> q;
      const robot::IkStatus s = robot::ik_nearest(d, poses.back(), q_near, q);
      if (s != robot::IkStatus::kOk) {
        r.error = ik_error(s);
        r.point = name;
        r.message = points.source + ":" + std::to_string(tp.line) + ": teach point '" + name +
                    "' (" + fmt("%.2f", tp.x_mm) + ", " + fmt("%.2f", tp.y_mm) + ", " +
                    fmt("%.2f", tp.z_mm) + " mm): " + ik_text(s);
        return r;
      }
      q_near = q;
    }
  }

  // 2. The Cartesian plan (core), one straight move per consecutive pair.
  if (path.size() - 1 > kMaxMoves) {
    r.error = PlanError::kTooManyMoves;
    r.message = points.source + ": the path has " + std::to_string(path.size() - 1) +
                " moves, the planner holds " + std::to_string(kMaxMoves);
    return r;
  }
  traj::MoveLimits<double> lim{{opt.v_max_m_s, opt.a_max_m_s2, opt.j_max_m_s3()},
                               opt.rotation_radius_m};
  Plan plan(opt.period_s);
  std::vector<traj::CartesianPoint<double>> cart;
  for (const robot::Pose<double>& p : poses) {
    cart.push_back({p.p, traj::quat_from_rotation(p.R)});
  }
  for (std::size_t i = 0; i + 1 < cart.size(); ++i) {
    const traj::PathStatus ps = plan.add(cart[i], cart[i + 1], lim);
    if (ps == traj::PathStatus::kOk) {
      continue;
    }
    r.error =
        ps == traj::PathStatus::kDegenerate ? PlanError::kDegenerateMove : PlanError::kBadLimits;
    r.segment = static_cast<int>(i);
    r.point = cx.segment_name(static_cast<int>(i));
    r.message = points.source + ": segment " + std::to_string(i + 1) + " " + r.point +
                (ps == traj::PathStatus::kDegenerate
                     ? ": start and end are the same pose"
                     : ": the S-curve refused the limits (or the move is too long)");
    return r;
  }
  for (std::size_t i = 0; i < plan.size(); ++i) {
    st.move_duration_s.push_back(plan.move(i).duration_s());
    st.move_first_tick.push_back(plan.move_first_tick(i));
    st.move_ticks.push_back(plan.move_ticks(i));
  }
  st.duration_s = plan.duration_s();

  // 3. Interpolate and solve every tick (IK nearest the previous tick's solution).
  traj::PathCursor<double, kMaxMoves> cursor(plan);
  traj::PathSample<double> s{};
  std::vector<int> tick_move;         // segment of each tick
  std::vector<traj::QueuedPoint> qq;  // the same queue as Q3.28, as the controller gets it
  JointVec<double> q_prev = opt.q_seed_rad;
  if (plan.size() == 0) {
    // A single point: the queue is that point alone.
    s.p_m = cart[0].p_m;
    s.q_wxyz = cart[0].q_wxyz;
    s.tick = 0;
    s.move_index = 0;
    s.last = true;
  }
  bool have = plan.size() == 0 ? true : cursor.next(s);
  while (have) {
    const int move = plan.size() == 0 ? -1 : static_cast<int>(s.move_index);
    const std::int64_t k = s.tick;
    const Mat3<double> R = traj::rotation_from_quat(s.q_wxyz);
    JointVec<double> q;
    const robot::IkStatus is = robot::ik_nearest(d, robot::Pose<double>{R, s.p_m}, q_prev, q);
    if (is != robot::IkStatus::kOk) {
      q_out.clear();
      return cx.fail(ik_error(is), k, move, -1, 0.0, 0.0,
                     std::string(ik_text(is)) + " at (" + fmt("%.2f", s.p_m.x() * 1e3) + ", " +
                         fmt("%.2f", s.p_m.y() * 1e3) + ", " + fmt("%.2f", s.p_m.z() * 1e3) +
                         " mm)");
    }
    for (int j = 0; j < static_cast<int>(kNumJoints); ++j) {
      if (q(j) < d.q_min_rad(j) - kRangeSlack_rad || q(j) > d.q_max_rad(j) + kRangeSlack_rad) {
        q_out.clear();
        const double lim_v = q(j) < d.q_min_rad(j) ? d.q_min_rad(j) : d.q_max_rad(j);
        return cx.fail(PlanError::kOutOfJointRange, k, move, j, q(j), lim_v,
                       "joint " + joint_name(j) + " at " + fmt("%.4f", q(j)) +
                           " rad is outside Table 1 (limit " + fmt("%.4f", lim_v) + " rad)");
      }
    }
    // The solution must put the tool on the straight segment (and on the slerp orientation).
    const robot::Pose<double> fk = robot::forward_kinematics(d, q);
    const Vec3<double> a =
        move >= 0 ? plan.move(static_cast<std::size_t>(move)).start_m() : cart[0].p_m;
    const Vec3<double> b =
        move >= 0 ? plan.move(static_cast<std::size_t>(move)).end_m() : cart[0].p_m;
    const double dev = distance_to_segment(fk.p, a, b);
    st.max_path_error_m = std::max(st.max_path_error_m, dev);
    st.max_orientation_error_rad =
        std::max(st.max_orientation_error_rad, rotation_angle_between(fk.R, R));
    st.peak_path_speed_m_s = std::max(st.peak_path_speed_m_s, s.path_speed_m_s);
    if (dev > opt.path_tolerance_m) {
      q_out.clear();
      return cx.fail(PlanError::kPathDeviation, k, move, -1, dev, opt.path_tolerance_m,
                     "tool point " + fmt("%.3g", dev) + " m off the straight segment (tolerance " +
                         fmt("%.3g", opt.path_tolerance_m) + " m)");
    }
    traj::QueuedPoint p;
    std::size_t bad = 0;
    if (traj::rad_to_q28(q, p.q_q28, &bad) != traj::AngleStatus::kOk) {
      q_out.clear();
      const int j = static_cast<int>(bad);
      return cx.fail(PlanError::kAngleRange, k, move, j, q(j), traj::kQ28MaxRad,
                     "joint " + joint_name(j) + " at " + fmt("%.4f", q(j)) +
                         " rad is outside the Q3.28 range");
    }
    p.last = s.last;
    qq.push_back(p);
    q_out.push_back(q);
    tick_move.push_back(move);
    q_prev = q;
    have = plan.size() == 0 ? false : cursor.next(s);
  }
  const std::size_t n = q_out.size();

  // 4. Derivatives exactly as the controller will see them: the Q3.28 queue through the
  //    five-point window (its output at tick k is point k - 2; here indexed by point).
  std::vector<JointVec<double>> qd(n, JointVec<double>::Zero()), qdd(n, JointVec<double>::Zero());
  {
    traj::DiffWindow<double> window(opt.period_s);
    auto take = [&](traj::WindowStatus ws, const traj::DiffOutput<double>& o) {
      if (ws == traj::WindowStatus::kOk) {
        qd[o.index] = o.qd_rad_s;
        qdd[o.index] = o.qdd_rad_s2;
      }
    };
    traj::DiffOutput<double> o;
    for (const traj::QueuedPoint& p : qq) {
      take(window.step(&p, o), o);
    }
    for (int i = 0; i < 2; ++i) {
      take(window.step(nullptr, o), o);
    }
  }

  // 5. Limits, in tick order; the first violation refuses the plan. A step above qd_max·T
  //    that stands out from its neighbours (3x both) is an IK branch flip; one inside a smooth
  //    run is the velocity limit, reported as such. A flip also inflates the five-point
  //    derivatives of the two ticks before it, so it is looked for first and reported from
  //    there on.
  st.peak_qd_tick.assign(kNumJoints, 0);
  st.peak_qdd_tick.assign(kNumJoints, 0);
  auto step_of = [&](std::size_t k, int j) {
    return k == 0 || k >= n ? 0.0 : std::abs(q_out[k](j) - q_out[k - 1](j));
  };
  auto is_flip = [&](std::size_t k, int j) {
    const double step = step_of(k, j);
    return step > d.qd_max_rad_s(j) * opt.period_s &&
           step > 3.0 * std::max(step_of(k - 1, j), step_of(k + 1, j));
  };
  std::size_t flip_tick = n;
  int flip_joint = -1;
  for (std::size_t k = 1; k < n && flip_joint < 0; ++k) {
    for (int j = 0; j < static_cast<int>(kNumJoints) && flip_joint < 0; ++j) {
      if (is_flip(k, j)) {
        flip_tick = k;
        flip_joint = j;
      }
    }
  }
  bool violated = false;
  for (std::size_t k = 0; k < n; ++k) {
    const std::int64_t tick = static_cast<std::int64_t>(k);
    const int move = tick_move[k];
    if (!violated && flip_joint >= 0 && k + 2 >= flip_tick) {
      const int j = flip_joint;
      const double step = step_of(flip_tick, j), max_step = d.qd_max_rad_s(j) * opt.period_s;
      cx.fail(PlanError::kJointStep, static_cast<std::int64_t>(flip_tick), tick_move[flip_tick], j,
              step, max_step,
              "joint " + joint_name(j) + " jumps " + fmt("%.5f", step) +
                  " rad in one tick, more than qd_max*T = " + fmt("%.5f", max_step) +
                  " rad (IK branch flip)");
      violated = true;
    }
    for (int j = 0; j < static_cast<int>(kNumJoints); ++j) {
      const double v = std::abs(qd[k](j)), acc = std::abs(qdd[k](j)), step = step_of(k, j);
      const std::size_t ju = static_cast<std::size_t>(j);
      if (v > st.peak_qd_rad_s(j)) {
        st.peak_qd_rad_s(j) = v;
        st.peak_qd_tick[ju] = static_cast<std::uint32_t>(k);
      }
      if (acc > st.peak_qdd_rad_s2(j)) {
        st.peak_qdd_rad_s2(j) = acc;
        st.peak_qdd_tick[ju] = static_cast<std::uint32_t>(k);
      }
      st.peak_step_rad(j) = std::max(st.peak_step_rad(j), step);
      if (violated) {
        continue;
      }
      if (step > d.qd_max_rad_s(j) * opt.period_s) {
        const double vel = std::max(v, step / opt.period_s);
        cx.fail(PlanError::kJointVelocity, tick, move, j, vel, d.qd_max_rad_s(j),
                "joint " + joint_name(j) + " velocity " + fmt("%.3f", vel) +
                    " rad/s exceeds qd_max " + fmt("%.3f", d.qd_max_rad_s(j)) + " rad/s");
      } else if (v > d.qd_max_rad_s(j)) {
        cx.fail(PlanError::kJointVelocity, tick, move, j, v, d.qd_max_rad_s(j),
                "joint " + joint_name(j) + " velocity " + fmt("%.3f", v) +
                    " rad/s exceeds qd_max " + fmt("%.3f", d.qd_max_rad_s(j)) + " rad/s");
      } else if (acc > d.qdd_max_rad_s2(j)) {
        cx.fail(PlanError::kJointAcceleration, tick, move, j, acc, d.qdd_max_rad_s2(j),
                "joint " + joint_name(j) + " acceleration " + fmt("%.1f", acc) +
                    " rad/s^2 exceeds qdd_max " + fmt("%.1f", d.qdd_max_rad_s2(j)) + " rad/s^2");
      } else {
        continue;
      }
      violated = true;
    }
  }
  if (violated) {
    q_out.clear();  // r holds the first violation; the peaks cover the whole plan
    return r;
  }
  st.ticks = q_out.size();
  return r;
}

}  // namespace ffdrive::sim
