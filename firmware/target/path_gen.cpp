// The product image's compiled-in trajectory (host program; the cross build compiles it with the
// host compiler and runs it at build time, like the golden generator). Plans the gate path from
// the taught points exactly as the host firmware does (sim::plan_path on
// host_sim/data/gate_points.csv, the default path and options: every check of the plan runs
// here, a refused plan fails the build) and writes it as a header: the points in Q3.28, the
// conversion the queue feeder makes on the host, and the first point in radians (the pose the
// gains are placed at).
//
//   path_gen OUT.hpp

#include <cstdio>
#include <string>
#include <vector>

#include "ffdrive/sim/planner.hpp"
#include "ffdrive/sim/teach_points.hpp"
#include "ffdrive/traj/angle_q28.hpp"

using namespace ffdrive;

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: path_gen OUT.hpp\n");
    return 2;
  }
  sim::TeachPoints points;
  const std::string file = sim::default_gate_points_file();
  if (const sim::TeachError e = sim::load_teach_points(file, points); !e.ok()) {
    std::fprintf(stderr, "path_gen: %s\n", e.what().c_str());
    return 1;
  }
  const std::vector<std::string> path = sim::default_gate_path();
  std::vector<JointVec<double>> q;
  const sim::PlanResult plan = sim::plan_path(points, path, sim::PlanOptions{}, q);
  if (!plan.ok()) {
    std::fprintf(stderr, "path_gen: plan refused: %s\n", plan.message.c_str());
    return 1;
  }
  std::string out =
      "#pragma once\n// GENERATED at build time by firmware/target/path_gen.cpp -- do not edit.\n"
      "// The gate path";
  for (const std::string& p : path)
    out += " " + p;
  out += " planned from host_sim/data/gate_points.csv (sim::plan_path, default options): " +
         std::to_string(q.size()) + " points, one per 1 ms tick, Q3.28.\n";
  out += "#include <cstddef>\n#include <cstdint>\n\nnamespace {\n\n";
  char buf[160];
  std::snprintf(buf, sizeof buf, "constexpr std::size_t kGatePathPoints = %zu;\n", q.size());
  out += buf;
  out += "// The first point in radians, as planned (the gains are placed there).\n";
  out += "constexpr double kGatePathFirstRad[6] = {";
  for (int j = 0; j < 6; ++j) {
    std::snprintf(buf, sizeof buf, "%s%.17g", j ? ", " : "", q[0](j));
    out += buf;
  }
  out += "};\n";
  out += "// clang-format off\nconstexpr std::int32_t kGatePathQ28[kGatePathPoints][6] = {\n";
  for (std::size_t i = 0; i < q.size(); ++i) {
    traj::JointVecQ28 p;
    std::size_t bad = 0;
    if (traj::rad_to_q28(q[i], p, &bad) != traj::AngleStatus::kOk) {
      std::fprintf(stderr, "path_gen: point %zu joint %zu not representable in Q3.28\n", i, bad);
      return 1;
    }
    std::snprintf(buf, sizeof buf, "    {%d, %d, %d, %d, %d, %d},\n", p(0), p(1), p(2), p(3), p(4),
                  p(5));
    out += buf;
  }
  out += "};\n// clang-format on\n\n}  // namespace\n";
  std::FILE* f = std::fopen(argv[1], "w");
  if (f == nullptr || std::fputs(out.c_str(), f) < 0 || std::fclose(f) != 0) {
    std::fprintf(stderr, "path_gen: cannot write %s\n", argv[1]);
    return 1;
  }
  std::printf("path_gen: %zu points (%.3f s) -> %s\n", q.size(), plan.stats.duration_s, argv[1]);
  return 0;
}
