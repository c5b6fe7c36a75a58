#pragma once
// Host-side planner and whole-plan check (paper §4): straight Cartesian moves between teach
// points with S-curve speed planning (core: traj/path.hpp), interpolated every T = 1 ms, inverse
// kinematics per point (nearest solution to the previous one), giving the joint queue Q.
//
// Before anything moves, the whole plan is checked and refused on the first violation:
//   - every teach point reachable and inside Table 1 (ik_nearest);
//   - every tick's pose reachable, not singular, inside Table 1, representable as Q3.28;
//   - no joint step larger than qd_max·T (an IK branch flip, or a velocity the drive cannot do);
//   - joint velocity and acceleration, computed by the very difference window the controller
//     uses (traj/diff_window.hpp on the Q3.28 queue), within qd_max and qdd_max;
//   - the tool point, from forward kinematics of the joint solution, within path_tolerance_m of
//     the straight segment (guards the IK itself).
// A refusal names the tick (and time), the segment between which teach points, the joint and
// the limit, e.g.
//   "gate_points.csv: tick 412 (t = 0.412 s) on segment 2 p7->p8: joint J1 velocity
//    7.012 rad/s exceeds qd_max 6.283 rad/s"

#include <cstdint>
#include <string>
#include <vector>

#include "ffdrive/robot/description.hpp"
#include "ffdrive/sim/teach_points.hpp"
#include "ffdrive/types.hpp"

namespace ffdrive::sim {

struct PlanOptions {
  // Paper §4: 1500 mm/s, 50 000 mm/s², jerk/acceleration ratio 50 s⁻¹ (j_max = 50·a_max).
  double v_max_m_s = 1.5;
  double a_max_m_s2 = 50.0;
  double jerk_ratio_per_s = 50.0;
  // Orientation is planned on angle·radius (see traj::MoveLimits): at 0.1 m a pure rotation runs
  // at ≤ 15 rad/s by the path limits; the joint checks bound it further.
  double rotation_radius_m = 0.1;
  double period_s = kTick_s;
  // The first IK solution is the one nearest this posture (then each tick's nearest the
  // previous tick's): elbow bent forward, wrist bent down (J5 = 90°), Table 1's mid-range.
  JointVec<double> q_seed_rad =
      (JointVec<double>() << 0.0, 0.0, 2.356194490192345, 0.0, 1.5707963267948966, 0.0).finished();
  // Forward-kinematics distance from the straight segment tolerated at any tick.
  double path_tolerance_m = 1e-6;
  const robot::Description* robot = nullptr;  // nullptr: robot::nominal()

  double j_max_m_s3() const { return jerk_ratio_per_s * a_max_m_s2; }
};

enum class PlanError {
  kOk,
  kBadPath,            // empty path, unknown point name (message from check_path_names)
  kBadLimits,          // a non-positive or non-finite option
  kTooManyMoves,       // more moves than the planner's fixed capacity
  kDegenerateMove,     // two consecutive identical points
  kUnreachable,        // no IK solution (outside the workspace)
  kSingular,           // IK singular (shoulder, elbow or wrist)
  kOutOfJointRange,    // solutions exist, none inside Table 1
  kAngleRange,         // a joint angle not representable as Q3.28 (|q| ≥ 8 rad)
  kJointStep,          // |Δq| > qd_max·T between consecutive ticks: IK branch flip or too fast
  kJointVelocity,      // |q̇| > qd_max
  kJointAcceleration,  // |q̈| > qdd_max
  kPathDeviation,      // FK of the solution off the straight segment by more than the tolerance
};

const char* to_string(PlanError e);

struct PlanStats {
  std::size_t ticks = 0;  // points in Q (the start point plus every move's ticks)
  double duration_s = 0.0;
  std::vector<double> move_duration_s;         // S-curve time of each move
  std::vector<std::uint32_t> move_first_tick;  // tick index of each move's first sample
  std::vector<std::uint32_t> move_ticks;       // ticks of each move (its last is the end point)
  JointVec<double> peak_qd_rad_s = JointVec<double>::Zero();
  JointVec<double> peak_qdd_rad_s2 = JointVec<double>::Zero();
  JointVec<double> peak_step_rad = JointVec<double>::Zero();  // max |Δq| per tick
  std::vector<std::uint32_t> peak_qd_tick, peak_qdd_tick;
  double max_path_error_m = 0.0;           // FK distance from the straight segment
  double max_orientation_error_rad = 0.0;  // FK orientation vs the slerp sample
  double peak_path_speed_m_s = 0.0;
};

struct PlanResult {
  PlanError error = PlanError::kOk;
  std::string message;     // one line, names point/tick, segment, joint and limit
  std::int64_t tick = -1;  // tick index of the violation (-1: not tied to a tick)
  int segment = -1;        // move index (0-based) the tick belongs to
  std::string point;       // teach point concerned, or "p7->p8" for a segment
  int joint = -1;          // 0-based joint index (-1: none)
  double value = 0.0;      // offending value and its limit, SI
  double limit = 0.0;
  PlanStats stats;

  bool ok() const { return error == PlanError::kOk; }
};

// Plans `path` (names of `points`), checks it and writes the joint queue Q (one entry per tick,
// rad) to q_out. On refusal q_out is cleared and the result says why.
PlanResult plan_path(const TeachPoints& points, const std::vector<std::string>& path,
                     const PlanOptions& options, std::vector<JointVec<double>>& q_out);

}  // namespace ffdrive::sim
