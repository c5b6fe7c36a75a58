// The host float controller on the product image's own inputs (tests/hil, check_hil.py's image
// scenario): builds Controller<float> as ffdrive_fw does at boot (the compiled-in parameters,
// the gains placed at the gate path's first point, the gate path queued on enable), then runs
// one tick per line of FEEDBACK — the drive's feedback the image received for each of its
// SYNCs, from the run's candump capture — with the image's enable and start at the ticks its
// report names. Writes per tick the state and the six motor torques (C99 hex floats): what the
// image should have sent on those readings, to compare with what it did send.
//
//   image_replay --params FILE.ffp --feedback FILE --enable-tick E --start-tick S --out FILE

#include <CLI/CLI.hpp>
#include <cstdio>
#include <string>
#include <vector>

#include "ffdrive/node/control_core.hpp"
#include "ffdrive/sim/can_setup.hpp"
#include "ffdrive/sim/cli.hpp"
#include "ffdrive/sim/ident_io.hpp"

using namespace ffdrive;

namespace {

constexpr const char* kProgram = "image_replay";

struct Cycles {
  std::uint32_t n = 0;
  std::uint32_t cycle_count() { return n; }
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"The host float controller on the product image's inputs (check_hil.py image).",
               kProgram};
  std::string params_file, feedback_file, out_file;
  std::uint32_t enable_tick = 0, start_tick = 0;
  app.add_option("--params", params_file, "the image's compiled-in parameter file")->required();
  app.add_option("--feedback", feedback_file,
                 "one line per tick: statusword and the six encoder counts")
      ->required();
  app.add_option("--enable-tick", enable_tick, "the tick the image's enable came in")->required();
  app.add_option("--start-tick", start_tick, "the tick the image's start came in")->required();
  app.add_option("--out", out_file, "per tick: state and six motor torques")->required();
  sim::cli::configure(app, "1 a file could not be read or written, or a command was refused");
  if (const int rc = sim::cli::parse(app, argc, argv); rc >= 0)
    return rc;

  const robot::Description& desc = robot::nominal();
  params::ParamSet set;
  std::string err;
  if (!sim::load_param_file(params_file, params::identity_of(desc), set, &err))
    return sim::cli::fail(kProgram, err);
  std::vector<JointVec<double>> q;
  if (!sim::plan_for_run("", "", q, err))
    return sim::cli::fail(kProgram, err);
  node::ControllerSetup setup;
  setup.method = control::Method::kComplete;
  setup.gain_pose_rad = q.front();
  node::ControlCore<float> core(desc, set.arm_params(), setup);
  control::Controller<float>& ctrl = core.controller();
  if (!set.payload_lumped && ctrl.set_payload(set.payload) != control::Refusal::kNone)
    return sim::cli::fail(kProgram, "the parameter file's payload was refused");
  core.feeder().set_points(q.data(), q.size());

  std::FILE* in = std::fopen(feedback_file.c_str(), "r");
  std::FILE* out = std::fopen(out_file.c_str(), "w");
  if (in == nullptr || out == nullptr)
    return sim::cli::fail(kProgram, "cannot open " + (in == nullptr ? feedback_file : out_file));
  Cycles clock;
  unsigned sw = 0;
  control::TickInput ti;
  std::uint32_t k = 0;
  while (std::fscanf(in, "%u %u %u %u %u %u %u", &sw, &ti.encoder_raw[0], &ti.encoder_raw[1],
                     &ti.encoder_raw[2], &ti.encoder_raw[3], &ti.encoder_raw[4],
                     &ti.encoder_raw[5]) == 7) {
    // The commands as the node executes them: in the drain before the tick (node.hpp).
    if (k == enable_tick) {
      if (ctrl.enable() != control::Refusal::kNone)
        return sim::cli::fail(kProgram, "enable refused at tick " + std::to_string(k));
      core.feeder().begin();
      core.feeder().feed(ctrl.queue());
    }
    if (k == start_tick && ctrl.start() != control::Refusal::kNone)
      return sim::cli::fail(kProgram, "start refused at tick " + std::to_string(k));
    ti.tick = k;
    ti.drive_fault = (sw & can::sw::kFault) != 0u;
    const control::TickOutput<float>& o = ctrl.tick(ti, clock);
    // As ffdrive_fw's keep_queue_fed.
    const control::State s = ctrl.state();
    if (s == control::State::kHolding || s == control::State::kTracking)
      core.feeder().feed(ctrl.queue());
    else
      core.feeder().stop();
    std::fprintf(out, "%u", static_cast<unsigned>(s));
    for (std::size_t j = 0; j < kNumJoints; ++j)
      std::fprintf(out, " %a", static_cast<double>(o.motor_torque_Nm[j]));
    std::fputc('\n', out);
    ++k;
  }
  std::fclose(in);
  if (std::fclose(out) != 0)
    return sim::cli::fail(kProgram, "cannot write " + out_file);
  std::printf("image_replay: %u ticks\n", k);
  return 0;
}
