// Golden tick vectors for the target images (host program; the cross build compiles it with
// the host compiler and runs it at build time, so a clean clone needs nothing committed).
//
//   golden_gen fixed|float OUT.hpp [MIN_TICKS]
//
// MIN_TICKS (default 5200) only shortens the run for the sanitizer tree's self-check; the
// images always get the full recording.
//
// Plans the gate path p3 -> p7 -> p8 -> p5 (paper §4: straight lines, S-curve 1.5 m/s,
// 50 m/s², j = 50·a; IK per 1 ms point) with the core's own planner pieces, then runs the
// scenario of firmware/target/replay.hpp — Controller<S> in the variant's scalar — closed loop
// against the rigid plant, lap after lap (forward, reverse, …) with the methods complete,
// gravity, pd in turn, until at least 5000 ticks are recorded. Writes, as a C++ header: the
// gate path (Q3.28), the RNEA model and PD gains as exact bit patterns, and per tick the inputs
// (encoder counts, command) and outputs (motor torque commands as bit patterns, state, power
// stage, saturation mask, faults).

// The recording integrates the plant with RK4 (80 RNEA calls per tick, 5 400 ticks): keep it
// optimised in the Debug+ASan tree too (the sanitizers still instrument it).
#if defined(__GNUC__) && !defined(__clang__) && !defined(__OPTIMIZE__)
#pragma GCC optimize("O2")
#endif

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "ffdrive/robot/ik.hpp"
#include "ffdrive/sim/rigid_plant.hpp"
#include "ffdrive/traj/path.hpp"
#include "ffdrive/variant.hpp"
#include "replay.hpp"

using namespace ffdrive;

namespace {

struct Teach {
  const char* name;
  double x_mm, y_mm, z_mm, a_deg, b_deg, g_deg;
};
// Table 2 of the paper (also host_sim/data/gate_points.csv, docs/trajectory.md).
constexpr Teach kP3{"p3", 264.31, 285.5, -54.50, 73.09, -8.18, 176.7};
constexpr Teach kP5{"p5", 385.91, -49.44, -54.54, 18.59, -8.17, 176.7};
constexpr Teach kP7{"p7", 186.82, 187.9, 260.6, 79.76, -33.61, 156.6};
constexpr Teach kP8{"p8", 256.53, -93.1, 258.47, 14.42, -33.15, 156.9};

traj::CartesianPoint<double> cartesian(const Teach& t) {
  const robot::Pose<double> p =
      robot::teach_pose(t.x_mm, t.y_mm, t.z_mm, t.a_deg, t.b_deg, t.g_deg);
  traj::CartesianPoint<double> c;
  c.p_m = p.p;
  c.q_wxyz = traj::quat_from_rotation(p.R);
  return c;
}

bool plan_gate(std::vector<traj::JointVecQ28>& out) {
  const auto& d = robot::nominal();
  traj::MoveLimits<double> lim{};
  lim.path.v_max_m_s = 1.5;
  lim.path.a_max_m_s2 = 50.0;
  lim.path.j_max_m_s3 = 50.0 * 50.0;
  lim.rotation_radius_m = 0.1;
  traj::PathPlan<double, 4> plan(kTick_s);
  const Teach* pts[] = {&kP3, &kP7, &kP8, &kP5};
  for (int i = 0; i < 3; ++i) {
    if (plan.add(cartesian(*pts[i]), cartesian(*pts[i + 1]), lim) != traj::PathStatus::kOk) {
      std::fprintf(stderr, "golden_gen: cannot plan %s -> %s\n", pts[i]->name, pts[i + 1]->name);
      return false;
    }
  }
  traj::PathCursor<double, 4> cursor(plan);
  cursor.rewind();
  // Elbow forward, wrist down (the host planner's seed), then each point nearest the last.
  JointVec<double> q;
  q << 0.0, 0.0, 2.356194490192345, 0.0, 1.5707963267948966, 0.0;
  traj::PathSample<double> s;
  while (cursor.next(s)) {
    const robot::Pose<double> pose{traj::rotation_from_quat(s.q_wxyz), s.p_m};
    if (robot::ik_nearest(d, pose, q, q) != robot::IkStatus::kOk) {
      std::fprintf(stderr, "golden_gen: IK failed at tick %u\n", s.tick);
      return false;
    }
    traj::JointVecQ28 qq;
    if (traj::rad_to_q28(q, qq) != traj::AngleStatus::kOk)
      return false;
    out.push_back(qq);
    if (s.last)
      break;
  }
  return !out.empty();
}

struct Row {
  std::uint32_t encoder[kNumJoints];
  replay::Command command;
  control::State state;
  bool power_on;
  std::uint8_t saturated_mask;
  std::uint32_t faults;
  std::uint32_t refused;
  std::int64_t torque_raw[kNumJoints];  // the Codec's raw pattern (int64 or float bits)
};

// Fake clock for the stage timers: the outputs must not depend on it.
struct Clock {
  std::uint32_t cycles = 0;
  std::uint32_t cycle_count() { return cycles += 7u; }
};

template <typename S>
int generate(const char* variant, const char* out_path, std::size_t min_ticks) {
  using Codec = replay::Codec<S>;
  std::vector<traj::JointVecQ28> gate;
  if (!plan_gate(gate))
    return 1;
  std::vector<std::int32_t> flat;
  for (const auto& p : gate)
    for (Eigen::Index j = 0; j < 6; ++j)
      flat.push_back(p(j));
  const auto* points = reinterpret_cast<const std::int32_t(*)[kNumJoints]>(flat.data());

  const auto& desc = robot::nominal();
  // Gains placed at the gate's first point, converted once: both sides use these exact bits.
  JointVec<double> q0 = traj::q28_to_rad<double>(gate.front());
  const control::Gains<double> gd = control::place_gains<double>(desc, q0);
  control::Gains<S> gains;
  gains.kp_Nm_per_rad = gd.kp_Nm_per_rad.cast<S>();
  gains.kd_Nms_per_rad = gd.kd_Nms_per_rad.cast<S>();
  auto rig = std::make_unique<replay::Rig<S>>(robot::make_rnea_model<S>(desc), gains);
  replay::LapFeeder feeder(points, static_cast<std::uint32_t>(gate.size()));
  sim::RigidPlant plant(desc);
  plant.reset(q0);
  Clock clock;

  // The schedule: enable, then per lap set the method, load the lap, start; wait for the end.
  const replay::Command methods[] = {replay::Command::kSetComplete, replay::Command::kSetGravity,
                                     replay::Command::kSetPd};
  std::vector<Row> rows;
  std::uint32_t lap = 0, holding_since = 0;
  bool was_holding = false;
  std::vector<std::uint32_t> lap_ticks;
  for (std::uint32_t t = 0;; ++t) {
    const auto st = rig->controller().state();
    const bool holding = st == control::State::kHolding;
    if (holding && !was_holding)
      holding_since = t;
    was_holding = holding;
    replay::Command c = replay::Command::kNone;
    if (t == 1) {
      c = replay::Command::kEnable;
    } else if (holding && t > 1) {
      const std::uint32_t w = t - holding_since;
      if (rows.size() >= min_ticks && w >= 100)
        break;
      if (rows.size() < min_ticks) {
        if (w == 50)
          c = methods[lap % 3];
        else if (w == 260)  // after the 200-tick method blend
          c = lap % 2 == 0 ? replay::Command::kLoadForward : replay::Command::kLoadReverse;
        else if (w == 262) {
          c = replay::Command::kStart;
          lap_ticks.push_back(t);
          ++lap;
        }
      }
    } else if (st == control::State::kFault) {
      std::fprintf(stderr, "golden_gen: controller faulted at tick %u (faults 0x%x)\n", t,
                   rig->controller().status().faults);
      return 1;
    }
    Row r{};
    const auto enc = plant.encoder_raw();
    for (std::size_t j = 0; j < kNumJoints; ++j)
      r.encoder[j] = enc[j];
    r.command = c;
    const auto& out = replay::step(*rig, feeder, t, r.encoder, c, clock);
    const auto& status = rig->controller().status();
    r.state = status.state;
    r.power_on = out.power_stage_on;
    r.saturated_mask = status.saturated_mask;
    r.faults = status.faults;
    r.refused = status.refused_commands;
    JointVec<double> tau;
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      r.torque_raw[j] = static_cast<std::int64_t>(Codec::encode(out.motor_torque_Nm[j]));
      tau(static_cast<Eigen::Index>(j)) =
          static_cast<double>(out.motor_torque_Nm[j]) * desc.drives[j].gear_ratio;
    }
    rows.push_back(r);
    plant.advance(tau);
    if (t > 100000) {
      std::fprintf(stderr, "golden_gen: scenario did not finish\n");
      return 1;
    }
  }
  if (rig->controller().status().refused_commands != 0u) {
    std::fprintf(stderr, "golden_gen: %u commands refused\n",
                 rig->controller().status().refused_commands);
    return 1;
  }

  // The recording must be replayable from its inputs alone: a fresh controller fed the recorded
  // encoder counts and commands (and a clock running at another rate) must reproduce every
  // output exactly, as the target image will be asked to.
  {
    auto again = std::make_unique<replay::Rig<S>>(rig->model(), gains);
    replay::LapFeeder feeder2(points, static_cast<std::uint32_t>(gate.size()));
    Clock other;
    other.cycles = 12345u;
    std::size_t bad = 0;
    for (std::size_t k = 0; k < rows.size(); ++k) {
      const Row& r = rows[k];
      const auto& out =
          replay::step(*again, feeder2, static_cast<std::uint32_t>(k), r.encoder, r.command, other);
      bool ok = again->controller().status().state == r.state && out.power_stage_on == r.power_on &&
                again->controller().status().saturated_mask == r.saturated_mask &&
                again->controller().status().faults == r.faults;
      for (std::size_t j = 0; j < kNumJoints; ++j)
        ok = ok &&
             static_cast<std::int64_t>(Codec::encode(out.motor_torque_Nm[j])) == r.torque_raw[j];
      if (!ok && bad++ == 0)
        std::fprintf(stderr, "golden_gen: replay on the host differs at tick %zu\n", k);
    }
    if (bad != 0) {
      std::fprintf(stderr, "golden_gen: %zu ticks not reproducible from the recorded inputs\n",
                   bad);
      return 1;
    }
  }

  // The model's scalars in the replay's fixed order.
  robot::RneaModel<S> model = rig->model();
  std::vector<typename Codec::Raw> model_raw;
  replay::for_each_scalar(model, [&](S& v) { model_raw.push_back(Codec::encode(v)); });

  std::ostringstream h;
  const char* raw_type = std::is_same_v<S, float>        ? "std::uint32_t"
                         : std::is_same_v<S, fixed::Q16> ? "std::int32_t"
                                                         : "std::int64_t";
  h << "#pragma once\n// Generated by tests/target/golden_gen.cpp (variant " << variant
    << ") at build time: do not edit.\n"
    << "// Gate path " << gate.size() << " points, " << rows.size() << " ticks, " << lap
    << " laps.\n#include <cstdint>\n\nnamespace ffdrive::golden {\n\n"
    << "inline constexpr const char* kVariant = \"" << variant << "\";\n"
    << "using Raw = " << raw_type << ";\n"
    << "inline constexpr std::uint32_t kGatePoints = " << gate.size() << ";\n"
    << "inline constexpr std::int32_t kGateQ28[kGatePoints][6] = {\n";
  for (const auto& p : gate) {
    h << "{";
    for (Eigen::Index j = 0; j < 6; ++j)
      h << p(j) << (j < 5 ? "," : "");
    h << "},\n";
  }
  h << "};\n\ninline constexpr std::uint32_t kModelScalars = " << model_raw.size() << ";\n"
    << "inline constexpr Raw kModelRaw[kModelScalars] = {";
  for (std::size_t i = 0; i < model_raw.size(); ++i)
    h << (i % 6 == 0 ? "\n" : " ") << model_raw[i] << (std::is_same_v<S, float> ? "u," : "ll,");
  h << "};\n\ninline constexpr Raw kKpRaw[6] = {";
  for (Eigen::Index j = 0; j < 6; ++j)
    h << Codec::encode(gains.kp_Nm_per_rad(j)) << (std::is_same_v<S, float> ? "u," : "ll,");
  h << "};\ninline constexpr Raw kKdRaw[6] = {";
  for (Eigen::Index j = 0; j < 6; ++j)
    h << Codec::encode(gains.kd_Nms_per_rad(j)) << (std::is_same_v<S, float> ? "u," : "ll,");
  h << "};\n\n// One recorded tick: inputs, then the outputs the image must reproduce.\n"
    << "struct Tick {\n  std::uint32_t encoder[6];\n  std::uint8_t command;\n"
    << "  std::uint8_t state;\n  std::uint8_t power_on;\n  std::uint8_t saturated_mask;\n"
    << "  std::uint32_t faults;\n  Raw torque[6];\n};\n\n"
    << "inline constexpr std::uint32_t kTicks = " << rows.size() << ";\n"
    << "inline constexpr Tick kTickData[kTicks] = {\n";
  for (const Row& r : rows) {
    h << "{{";
    for (std::size_t j = 0; j < kNumJoints; ++j)
      h << r.encoder[j] << "u" << (j < 5 ? "," : "");
    h << "}," << static_cast<int>(r.command) << "," << static_cast<int>(r.state) << ","
      << (r.power_on ? 1 : 0) << "," << static_cast<int>(r.saturated_mask) << "," << r.faults
      << "u,{";
    for (std::size_t j = 0; j < kNumJoints; ++j) {
      if (std::is_same_v<S, float>)
        h << static_cast<std::uint32_t>(r.torque_raw[j]) << "u";
      else
        h << r.torque_raw[j] << "ll";
      h << (j < 5 ? "," : "");
    }
    h << "}},\n";
  }
  h << "};\n\n}  // namespace ffdrive::golden\n";
  std::ofstream f(out_path);
  f << h.str();
  if (!f) {
    std::fprintf(stderr, "golden_gen: cannot write %s\n", out_path);
    return 1;
  }
  std::printf(
      "golden_gen: %s: %zu gate points, %zu ticks, %u laps, %u saturated ticks; a replay from "
      "the recorded inputs reproduces every tick\n",
      variant, gate.size(), rows.size(), lap, rig->controller().status().saturated_ticks);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3 && argc != 4) {
    std::fprintf(stderr, "usage: golden_gen fixed|float OUT.hpp [MIN_TICKS]\n");
    return 2;
  }
  const std::string v = argv[1];
  const std::size_t min_ticks = argc == 4 ? std::stoul(argv[3]) : 5200u;
  if (v == "fixed")
    return generate<M3Scalar>("fixed", argv[2], min_ticks);
  if (v == "float")
    return generate<float>("float", argv[2], min_ticks);
  std::fprintf(stderr, "golden_gen: unknown variant %s\n", argv[1]);
  return 2;
}
