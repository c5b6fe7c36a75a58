// Instructions per call of the tick's parts on the target (the performance goals of
// docs/performance.md), under QEMU with -icount shift=0 (one instruction per ns; SysTick on the
// 25 MHz processor clock counts once per 40 instructions, docs/target.md). Two images from this
// file, each for the M4F (float) and the M3 (Q31.32), built by scripts/bench.sh with the
// firmware's flags:
//   default               each operation kCalls times (RNEA variants, sin/cos, friction,
//                         angle conversions, scalar operations, difference window), mean
//                         per call minus the loop's own overhead
//   FFDRIVE_STAGES_TICK   the controller tick on the host benchmark's trajectory, with the
//                         controller's own stage timers read from SysTick, mean of 400 ticks
// Two images because GCC's inlining (and so whether a Q31.32 constant built from a double is
// folded at compile time or converted in soft float at run time) depends on what else the
// image contains: the operations are measured without the controller around them.
// The whole tick is counted by the replay images (scripts/target-icount.sh): this explains
// where the instructions go, it does not replace that count.
#include <array>
#include <cmath>
#include <cstdint>
#include <new>

#include "ffdrive/control/controller.hpp"
#include "ffdrive/control/setup.hpp"
#include "ffdrive/math.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "ffdrive/traj/angle_q28.hpp"
#include "ffdrive/traj/diff_window.hpp"
#include "mps2.hpp"

#if defined(FFDRIVE_VARIANT_FIXED)
#include "ffdrive/variant.hpp"
using Scalar = ffdrive::M3Scalar;
#define FFDRIVE_VARIANT_NAME "Controller scalar Q15.16 (M3)"
#else
using Scalar = float;
#define FFDRIVE_VARIANT_NAME "Controller scalar float (M4F)"
#endif

using namespace ffdrive;

extern "C" void ISR_SysTick() {}

namespace {

constexpr std::uint32_t kCalls = 200;
constexpr std::uint32_t kInstructionsPerCount = 40;  // 1 GHz virtual / 25 MHz SysTick
constexpr std::size_t kStates = 8;
constexpr int kOps = 16;  // operations per call in the per-operation stages

// Free-running SysTick without its interrupt: the 24-bit counter counts down from 2^24 - 1.
void counter_start() {
  target::reg(target::kSystRvr) = 0x00FFFFFFu;
  target::reg(target::kSystCvr) = 0u;
  target::reg(target::kSystCsr) = 0x5u;  // ENABLE | CLKSOURCE=processor, no TICKINT
}
std::uint32_t elapsed_counts(std::uint32_t from, std::uint32_t to) {
  return (from - to) & 0x00FFFFFFu;  // counts down, wraps at 2^24
}

inline void barrier() {
  __asm volatile("" ::: "memory");
}
// The value is used (its address escapes into an empty asm): the call cannot be dropped.
template <typename T>
inline void keep(const T& v) {
  __asm volatile("" : : "r"(&v) : "memory");
}

struct Inputs {
  std::array<JointVec<Scalar>, kStates> q, qd, qdd;
};

// Moving states inside Table 1 (the orders of the gate path's speeds and accelerations).
void make_inputs(Inputs& in) {
  for (std::size_t k = 0; k < kStates; ++k) {
    const double s = static_cast<double>(k) / static_cast<double>(kStates);
    JointVec<double> q, qd, qdd;
    q << 0.3 + 0.2 * s, 0.4 - 0.1 * s, 1.9 + 0.1 * s, 0.2 + 0.3 * s, -0.6 + 0.2 * s, 0.5 - 0.4 * s;
    qd << 2.0 - s, -1.5 + s, 2.5, 3.0 - 2.0 * s, -2.0, 4.0 * s;
    qdd << 30.0, -20.0 + 10.0 * s, 40.0, 50.0 * s, -30.0, 60.0 - 20.0 * s;
    for (Eigen::Index j = 0; j < 6; ++j) {
      in.q[k](j) = static_cast<Scalar>(q(j));
      in.qd[k](j) = static_cast<Scalar>(qd(j));
      in.qdd[k](j) = static_cast<Scalar>(qdd(j));
    }
  }
}

// Mean instructions per call of f(k), k cycling over the states; `overhead` is subtracted.
template <typename F>
std::uint32_t measure(F&& f, std::uint32_t overhead) {
  const std::uint32_t t0 = target::systick_value();
  for (std::uint32_t i = 0; i < kCalls; ++i) {
    f(i % kStates);
    barrier();
  }
  const std::uint32_t t1 = target::systick_value();
  const std::uint32_t total = elapsed_counts(t0, t1) * kInstructionsPerCount / kCalls;
  return total > overhead ? total - overhead : 0u;
}

void print(const char* name, std::uint32_t value) {
  char line[96];
  char* p = line;
  for (const char* s = "stage "; *s != '\0'; ++s)
    *p++ = *s;
  for (const char* s = name; *s != '\0'; ++s)
    *p++ = *s;
  *p++ = ' ';
  p = target::format_u32(p, value);
  *p++ = '\n';
  *p = '\0';
  target::semihost_write(line);
}

robot::RneaModel<Scalar> g_model;  // static storage: the workspaces do not fit a small stack
robot::RneaData<Scalar> g_data;
Inputs g_in;
traj::QueuedPoint g_points[kStates * 4];

#ifdef FFDRIVE_STAGES_TICK
// ---- the tick, stage by stage ----------------------------------------------------------------

// The controller's own stage timers read this clock: SysTick counts since the last restart()
// (one count = 40 instructions). Restarted before every tick so the 24-bit counter never wraps
// inside one.
struct StageClock {
  void restart() {
    target::reg(target::kSystCvr) = 0u;  // clears; the next count reloads 2^24 - 1
    while (target::systick_value() == 0u) {
    }
  }
  std::uint32_t cycle_count() { return 0x00FFFFFFu - target::systick_value(); }
};

constexpr std::size_t kPeriod_ticks = 1000;
constexpr double kPi = 3.14159265358979323846;

// The host benchmark's trajectory (tests/bench/bench_main.cpp): q = pose - A cos(2 pi t / 1 s).
JointVec<double> trajectory_point(std::size_t k) {
  JointVec<double> pose, amp;
  pose << 0.3, 0.4, 1.9, 0.2, -0.6, 0.5;
  amp << 0.4, 0.3, 0.3, 0.5, 0.4, 0.6;
  const double t =
      2.0 * kPi * static_cast<double>(k % kPeriod_ticks) / static_cast<double>(kPeriod_ticks);
  return pose - amp * std::cos(t);
}

traj::QueuedPoint queued_point(std::size_t k) {
  traj::QueuedPoint p;
  (void)traj::rad_to_q28(trajectory_point(k), p.q_q28);
  p.last = false;
  return p;
}

// Encoder counts of the queued point k (a perfectly following arm, as on the host).
std::array<std::uint32_t, kNumJoints> encoder_counts(std::size_t k) {
  const auto& d = robot::nominal();
  const traj::QueuedPoint p = queued_point(k);
  std::array<std::uint32_t, kNumJoints> raw{};
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const double cpr = d.drives[j].gear_ratio * d.drives[j].encoder_counts_per_rev / (2.0 * kPi);
    const double c = traj::q28_to_rad<double>(p.q_q28(static_cast<Eigen::Index>(j))) * cpr;
    raw[j] = static_cast<std::uint32_t>(static_cast<std::int32_t>(c >= 0.0 ? c + 0.5 : c - 0.5));
  }
  return raw;
}

struct TickResult {
  std::uint32_t tick = 0;
  std::array<std::uint32_t, control::kNumStages> stage{};
  bool ok = false;
};

constexpr std::uint32_t kTimedTicks = 400;

// Boots, enables and starts a controller on the trajectory, then times kTimedTicks ticks.
TickResult time_ticks(control::Controller<Scalar>& ctrl) {
  TickResult res;
  StageClock clock;
  control::TickInput in;
  std::size_t pushed = 0;
  std::uint32_t tick = 0;
  auto run = [&](std::size_t encoder_point) {
    in.tick = tick++;
    in.encoder_raw = encoder_counts(encoder_point);
    clock.restart();
    ctrl.tick(in, clock);
  };
  run(0);
  if (ctrl.enable() != control::Refusal::kNone)
    return res;
  for (int i = 0; i < 5; ++i)
    run(0);
  for (; pushed < 8; ++pushed)
    ctrl.queue().push(queued_point(pushed));
  if (ctrl.start() != control::Refusal::kNone)
    return res;
  // Warm-up, the arm one tick behind; then the tracked point is a constant lag behind the newest.
  std::size_t tracked = 0;
  for (int i = 0; i < 40; ++i) {
    ctrl.queue().push(queued_point(pushed++));
    run(tracked);
    const JointVec<Scalar>& q_ref = ctrl.status().q_ref_rad;
    double best = 1e300;
    for (std::size_t k = pushed > 16 ? pushed - 16 : 0; k < pushed; ++k) {
      const traj::QueuedPoint p = queued_point(k);
      double dist = 0.0;
      for (Eigen::Index j = 0; j < 6; ++j) {
        const double e = traj::q28_to_rad<double>(p.q_q28(j)) - static_cast<double>(q_ref(j));
        dist += e * e;
      }
      if (dist < best) {
        best = dist;
        tracked = k;
      }
    }
  }
  const std::size_t lag = pushed - tracked;
  std::uint64_t sum_tick = 0;
  std::array<std::uint64_t, control::kNumStages> sum_stage{};
  for (std::uint32_t i = 0; i < kTimedTicks; ++i) {
    ctrl.queue().push(queued_point(pushed++));
    run(pushed - lag);
    const auto& tm = ctrl.status().timers;
    sum_tick += tm.tick_last_cycles;
    for (std::size_t s = 0; s < control::kNumStages; ++s)
      sum_stage[s] += tm.last_cycles[s];
  }
  const auto& st = ctrl.status();
  res.ok = ctrl.state() == control::State::kTracking && st.faults == 0u && st.fault_history == 0u &&
           st.saturated_ticks == 0u;
  res.tick = static_cast<std::uint32_t>(sum_tick * kInstructionsPerCount / kTimedTicks);
  for (std::size_t s = 0; s < control::kNumStages; ++s)
    res.stage[s] = static_cast<std::uint32_t>(sum_stage[s] * kInstructionsPerCount / kTimedTicks);
  return res;
}

control::ControllerConfig<Scalar> tick_config(control::Method method) {
  const auto& d = robot::nominal();
  const auto gd = control::place_gains<double>(d, trajectory_point(0));
  control::Gains<Scalar> g;
  for (Eigen::Index j = 0; j < 6; ++j) {
    g.kp_Nm_per_rad(j) = static_cast<Scalar>(gd.kp_Nm_per_rad(j));
    g.kd_Nms_per_rad(j) = static_cast<Scalar>(gd.kd_Nms_per_rad(j));
  }
  return control::make_config<Scalar>(d, g, method);
}

// Returns false if a rig did not track cleanly.
bool print_tick_stages() {
  static const char* const kMethod[] = {"pd", "gravity", "complete"};
  static const control::Method kMethods[] = {control::Method::kPd, control::Method::kGravity,
                                             control::Method::kComplete};
  static const char* const kStage[] = {"encoders", "reference", "feedforward", "feedback",
                                       "output"};
  bool all_ok = true;
  for (int m = 0; m < 3; ++m) {
    static control::Controller<Scalar>* ctrl = nullptr;
    alignas(control::Controller<Scalar>) static unsigned char
        storage[sizeof(control::Controller<Scalar>)];
    ctrl = new (storage) control::Controller<Scalar>(tick_config(kMethods[m]), g_model);
    const TickResult r = time_ticks(*ctrl);
    ctrl->~Controller();
    all_ok = all_ok && r.ok;
    char name[40];
    char* p = name;
    for (const char* s = "tick_"; *s != '\0'; ++s)
      *p++ = *s;
    for (const char* s = kMethod[m]; *s != '\0'; ++s)
      *p++ = *s;
    *p = '\0';
    print(name, r.tick);
    for (int s = 0; s < control::kNumStages; ++s) {
      char full[64];
      char* q = full;
      for (const char* c = name; *c != '\0'; ++c)
        *q++ = *c;
      *q++ = '.';
      for (const char* c = kStage[s]; *c != '\0'; ++c)
        *q++ = *c;
      *q = '\0';
      print(full, r.stage[static_cast<std::size_t>(s)]);
    }
  }
  return all_ok;
}
#endif  // FFDRIVE_STAGES_TICK

}  // namespace

int main() {
  target::semihost_write("ffdrive target stages: " FFDRIVE_VARIANT_NAME "\n");
  g_model = robot::make_rnea_model<Scalar>(robot::nominal());
  make_inputs(g_in);
  for (std::size_t k = 0; k < kStates * 4; ++k) {
    JointVec<double> q;
    const double t = 1e-3 * static_cast<double>(k);
    q << 0.3 + 0.5 * t * t, 0.4 - t, 1.9 + 2.0 * t, 0.2, -0.6 + t, 0.5 + 3.0 * t;
    if (traj::rad_to_q28(q, g_points[k].q_q28) != traj::AngleStatus::kOk)
      return 1;
  }
  counter_start();
#ifdef FFDRIVE_STAGES_TICK
  if (!print_tick_stages()) {
    target::semihost_write("a tick rig did not track without fault\nFAIL\n");
    return 1;
  }
#else
  // The loop itself with a call that only reads one input.
  const std::uint32_t overhead = measure([](std::size_t k) { keep(g_in.q[k](0)); }, 0u);
  print("loop_overhead", overhead);

  // The tick's feedforward stage: SI in and out (the normalised units' conversion and input
  // limits included for Q15.16).
  static control::Feedforward<Scalar> ff(g_model);
  print("feedforward_complete", measure(
                                    [](std::size_t k) {
                                      const auto& t = ff.total(g_in.q[k], g_in.qd[k], g_in.qdd[k]);
                                      keep(t(5));
                                    },
                                    overhead));
  print("feedforward_gravity", measure(
                                   [](std::size_t k) {
                                     const auto& t = ff.gravity(g_in.q[k]);
                                     keep(t(5));
                                   },
                                   overhead));
#if !defined(FFDRIVE_VARIANT_FIXED)  // Q15.16's recursion takes model units: the stage above
  print("rnea_terms", measure(
                          [](std::size_t k) {
                            const auto& t = robot::inverse_dynamics_terms(
                                g_model, g_data, g_in.q[k], g_in.qd[k], g_in.qdd[k]);
                            keep(t.total(5));
                          },
                          overhead));
  print("rnea", measure(
                    [](std::size_t k) {
                      const auto& t = robot::inverse_dynamics(g_model, g_data, g_in.q[k],
                                                              g_in.qd[k], g_in.qdd[k]);
                      keep(t(5));
                    },
                    overhead));
  print("gravity", measure(
                       [](std::size_t k) {
                         const auto& t = robot::gravity(g_model, g_data, g_in.q[k]);
                         keep(t(5));
                       },
                       overhead));
#endif
  print("sincos6", measure(
                       [](std::size_t k) {
                         Scalar acc = Scalar(0);
                         for (Eigen::Index j = 0; j < 6; ++j)
                           acc = acc + math::sin(g_in.q[k](j)) + math::cos(g_in.q[k](j));
                         keep(acc);
                       },
                       overhead));
  print("friction6", measure(
                         [](std::size_t k) {
                           Scalar acc = Scalar(0);
                           for (Eigen::Index j = 0; j < 6; ++j)
                             acc = acc + robot::friction_torque(g_model, j, g_in.qd[k](j));
                           keep(acc);
                         },
                         overhead));
  print("q28_to_rad6", measure(
                           [](std::size_t k) {
                             Scalar acc = Scalar(0);
                             for (Eigen::Index j = 0; j < 6; ++j)
                               acc = acc + traj::q28_to_rad<Scalar>(g_points[k].q_q28(j));
                             keep(acc);
                           },
                           overhead));
  // Scalar operations, per operation: a chain of kOps dependent ones per call.
  print("op_mul", measure(
                      [](std::size_t k) {
                        Scalar x = g_in.q[k](0);
                        const Scalar y = g_in.q[k](1);
                        for (int i = 0; i < kOps; ++i)
                          x = x * y;
                        keep(x);
                      },
                      overhead) /
                      kOps);
  print("op_div", measure(
                      [](std::size_t k) {
                        Scalar x = g_in.qdd[k](0);
                        const Scalar y = g_in.q[k](2);
                        for (int i = 0; i < kOps; ++i)
                          x = x / y;
                        keep(x);
                      },
                      overhead) /
                      kOps);
  print("op_add", measure(
                      [](std::size_t k) {
                        Scalar x = g_in.q[k](0);
                        const Scalar y = g_in.q[k](1);
                        for (int i = 0; i < kOps; ++i)
                          x = x + y;
                        keep(x);
                      },
                      overhead) /
                      kOps);
  print("op_sqrt", measure(
                       [](std::size_t k) {
                         Scalar x = g_in.qdd[k](2);
                         for (int i = 0; i < kOps; ++i)
                           x = math::sqrt(x) + Scalar(1);
                         keep(x);
                       },
                       overhead) /
                       kOps);
  {
    static traj::DiffWindow<Scalar> w(kTick_s);
    static traj::DiffOutput<Scalar> out;
    static std::uint32_t next = 0;
    for (; next < 8; ++next)
      w.step(&g_points[next], out);
    print("difference5", measure(
                             [](std::size_t) {
                               w.step(&g_points[next % (kStates * 4)], out);
                               next = next + 1;
                               keep(out.qdd_rad_s2(5));
                             },
                             overhead));
    if (out.rule != traj::DiffRule::kCentral) {
      target::semihost_write("difference window not on the five-point rule\nFAIL\n");
      return 1;
    }
  }
#endif
  target::reg(target::kSystCsr) = 0u;
  target::semihost_write("PASS\n");
  return 0;
}
