// Instructions per call of the tick's stages on the target (issue 11): the image runs each
// stage kCalls times under QEMU with -icount shift=0 (one instruction per ns; SysTick on the
// 25 MHz processor clock counts once per 40 instructions, spec §8) and prints the mean, minus
// the loop's own overhead. scripts/bench.sh builds it for the M4F (float) and the M3 (Q31.32)
// with the firmware's flags and turns the output into build/bench/target_stages.json; the
// whole tick is counted by the replay images (scripts/target-icount.sh). This explains where
// the tick's instructions go, it does not replace that count.
#include <array>
#include <cstdint>

#include "ffdrive/math.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/rnea.hpp"
#include "ffdrive/traj/angle_q28.hpp"
#include "ffdrive/traj/diff_window.hpp"
#include "mps2.hpp"

#ifdef FFDRIVE_VARIANT_FIXED
#include "ffdrive/fixed/fixed.hpp"
using Scalar = ffdrive::fixed::Fixed;
#define FFDRIVE_VARIANT_NAME "Controller scalar Q31.32 (M3)"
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

  // The loop itself with a call that only reads one input.
  const std::uint32_t overhead = measure([](std::size_t k) { keep(g_in.q[k](0)); }, 0u);
  print("loop_overhead", overhead);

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
  {
    static traj::DiffWindow<Scalar> w(static_cast<Scalar>(kTick_s));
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
  target::reg(target::kSystCsr) = 0u;
  target::semihost_write("PASS\n");
  return 0;
}
