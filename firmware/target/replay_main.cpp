// Golden-vector replay image: the 1 ms control ISR on SysTick runs the real controller tick
// (Controller<float> on the M4F, Controller<Q16> on the M3) on encoder counts the host
// recorded, through the target HAL's drive registers, and compares every tick's outputs with
// the host's: bit for bit in fixed point; within 1e-5 relative in float (sinf/cosf of newlib
// and glibc may differ by an ulp). Prints the result and the instructions per tick of each
// method (SysTick counts × 40 under `-icount shift=0`, docs/target.md) through semihosting, exits
// non-zero on a mismatch.

#include <cstdint>
#include <cstring>
#include <new>

#include "ffdrive/variant.hpp"
#include "golden.hpp"  // generated at build time by tests/target/golden_gen.cpp
#include "mps2.hpp"
#include "replay.hpp"
#include "target_hal.hpp"

#if defined(FFDRIVE_VARIANT_FIXED)
using Scalar = ffdrive::M3Scalar;
#else
using Scalar = float;
#endif

namespace {

using namespace ffdrive;
using Codec = replay::Codec<Scalar>;
static_assert(std::is_same_v<Codec::Raw, golden::Raw>, "golden vectors of the other variant");

// Under -icount shift=0 one instruction is 1 ns and SysTick (25 MHz) counts every 40 ns.
constexpr std::uint32_t kInstructionsPerSysTickCount = 40;
// Float variant: |target − host| <= kRelTol·|host| + kAbsTol (motor side, N·m). The floor is
// 1e-5 of the smallest motor's rated torque (0.16 N·m), for torques crossing zero.
constexpr float kRelTol = 1e-5f;
constexpr float kAbsTol = 1.6e-6f;
#if defined(FFDRIVE_REPLAY_INJECT_MISMATCH)
constexpr std::uint32_t kInjectTick = 3000;  // tracking, inside every recording (>= 5200 ticks)
#endif

target::DriveRegisters g_regs;  // the drive's current-loop interface (RAM on QEMU)
target::TargetHal g_hal(g_regs);

replay::Rig<Scalar>* g_rig = nullptr;
replay::LapFeeder g_feeder(golden::kGateQ28, golden::kGatePoints);

volatile std::uint32_t g_next = 0;  // next golden tick
volatile bool g_done = false;

struct Result {
  std::uint32_t torque_mismatch = 0;  // ticks with a torque outside tolerance (or not bit-equal)
  std::uint32_t status_mismatch = 0;  // ticks with another state / power / saturation / fault
  std::uint32_t bit_equal = 0;        // ticks whose six torques are bit-identical
  std::uint32_t first_bad = 0xFFFFFFFFu;
  float max_rel = 0.0f;  // float variant: largest |diff| / max(|host|, floor)
  std::uint64_t cycles[control::kNumMethods] = {};
  std::uint32_t ticks[control::kNumMethods] = {};
  std::uint32_t max_cycles[control::kNumMethods] = {};
};
Result g_result;

// Writes the golden encoder counts where the drive would latch them.
void latch_encoders(std::uint32_t k) {
  for (std::size_t j = 0; j < kNumJoints; ++j)
    g_regs.encoder_raw[j] = golden::kTickData[k].encoder[j];
  g_regs.encoder_status = 0u;
}

void compare(std::uint32_t k, const control::TickOutput<Scalar>& out) {
  const golden::Tick& g = golden::kTickData[k];
  const auto& st = g_rig->controller().status();
  bool torque_ok = true, equal = true;
  for (std::size_t j = 0; j < kNumJoints; ++j) {
    const Scalar host = Codec::decode(g.torque[j]);
    Scalar mine = out.motor_torque_Nm[j];
#if defined(FFDRIVE_REPLAY_INJECT_MISMATCH)
    // Self-check image: one torque off by the smallest amount the comparison must catch.
    if (k == kInjectTick && j == 2) {
#if defined(FFDRIVE_VARIANT_FIXED)
      mine = Scalar::from_raw(mine.raw() + 1);  // one LSB: 1.5e-5 N·m
#else
      mine = mine + (2.0f * kRelTol * (mine < 0.0f ? -mine : mine) + 2.0f * kAbsTol);
#endif
    }
#endif
    if (Codec::encode(mine) != g.torque[j])
      equal = false;
#if defined(FFDRIVE_VARIANT_FIXED)
    torque_ok = torque_ok && mine == host;
#else
    const float diff = mine > host ? mine - host : host - mine;
    const float mag = host < 0.0f ? -host : host;
    torque_ok = torque_ok && diff <= kRelTol * mag + kAbsTol;
    const float rel = diff / (mag > kAbsTol / kRelTol ? mag : kAbsTol / kRelTol);
    if (rel > g_result.max_rel)
      g_result.max_rel = rel;
#endif
  }
  const bool status_ok = static_cast<std::uint8_t>(st.state) == g.state &&
                         (out.power_stage_on ? 1u : 0u) == g.power_on &&
                         st.saturated_mask == g.saturated_mask && st.faults == g.faults;
  if (equal)
    ++g_result.bit_equal;
  if (!torque_ok)
    ++g_result.torque_mismatch;
  if (!status_ok)
    ++g_result.status_mismatch;
  if ((!torque_ok || !status_ok) && g_result.first_bad == 0xFFFFFFFFu)
    g_result.first_bad = k;
  // Instructions of the controller tick itself, while tracking with a settled method.
  if (st.state == control::State::kTracking) {
    const auto m = static_cast<std::size_t>(st.method);
    const std::uint32_t c = st.timers.tick_last_cycles;
    g_result.cycles[m] += c;
    ++g_result.ticks[m];
    if (c > g_result.max_cycles[m])
      g_result.max_cycles[m] = c;
  }
}

}  // namespace

// The 1 ms control interrupt: read the drive registers, run the tick, write the torques.
extern "C" void ISR_SysTick() {
  if (g_done)
    return;
  const std::uint32_t k = g_next;
  hal::EncoderRaw raw{};
  const bool read_ok = g_hal.read_encoders(raw);
  std::uint32_t enc[kNumJoints];
  for (std::size_t j = 0; j < kNumJoints; ++j)
    enc[j] = raw[j];
  (void)read_ok;  // always valid in the recording; the controller sees encoder_read_ok = true
  const auto c = static_cast<replay::Command>(golden::kTickData[k].command);
  const auto& out = replay::step(*g_rig, g_feeder, k, enc, c, g_hal);
  hal::MotorTorque torque{};
  for (std::size_t j = 0; j < kNumJoints; ++j)
    torque[j] = static_cast<float>(out.motor_torque_Nm[j]);
  g_hal.write_motor_torque(torque);
  g_hal.set_power_stage(out.power_stage_on);
  compare(k, out);
  if (k + 1u >= golden::kTicks) {
    g_done = true;
  } else {
    g_next = k + 1u;
    latch_encoders(k + 1u);
  }
}

namespace {

void print(const char* label, std::uint32_t v) {
  char line[96];
  char* p = line;
  for (const char* s = label; *s != '\0'; ++s)
    *p++ = *s;
  p = target::format_u32(p, v);
  *p++ = '\n';
  *p = '\0';
  target::semihost_write(line);
}

// The controller lives in .bss: no heap, nothing big on the stack.
alignas(replay::Rig<Scalar>) unsigned char g_rig_storage[sizeof(replay::Rig<Scalar>)];

}  // namespace

int main() {
  using namespace ffdrive::target;
  ffdrive::target::paint_stack();
#if defined(FFDRIVE_VARIANT_FIXED)
  semihost_write("ffdrive replay image: Controller<Q16> (Q15.16)\n");
#else
  semihost_write("ffdrive replay image: Controller<float>\n");
#endif
  // The RNEA is compiled for the arm's DH structure: a description that breaks it stops the
  // boot here, with the row named (make_rnea_model would trap).
  {
    const robot::DhCheck dh = robot::check_dh_structure(robot::nominal());
    if (dh.error != robot::DhError::kOk) {
      semihost_write("DH structure: ");
      semihost_write(robot::to_string(dh.error));
      print(" in row (0-based) ", static_cast<std::uint32_t>(dh.row));
      semihost_write("FAIL\n");
      return 1;
    }
    semihost_write("DH structure: ok\n");
  }
  // Model and gains: the host's exact bit patterns (the description's cos/sin in this libm
  // may differ by an ulp; the image must run on the same constants).
  robot::RneaModel<Scalar> model{};
  std::uint32_t i = 0;
  replay::for_each_scalar(model, [&](Scalar& v) { v = Codec::decode(golden::kModelRaw[i++]); });
  control::Gains<Scalar> gains;
  for (Eigen::Index j = 0; j < 6; ++j) {
    gains.kp_Nm_per_rad(j) = Codec::decode(golden::kKpRaw[j]);
    gains.kd_Nms_per_rad(j) = Codec::decode(golden::kKdRaw[j]);
  }
  // For the record: how the model built here from the description compares.
  {
    robot::RneaModel<Scalar> own = robot::make_rnea_model<Scalar>(robot::nominal());
    std::uint32_t differ = 0, n = 0;
    replay::for_each_scalar(own, [&](Scalar& v) {
      if (Codec::encode(v) != golden::kModelRaw[n++])
        ++differ;
    });
    print("model scalars built on target that differ from the host's: ", differ);
  }
  g_rig = new (g_rig_storage) replay::Rig<Scalar>(model, gains);
#if defined(FFDRIVE_VARIANT_FIXED)
  fixed::reset_saturation_counters();
#endif
  latch_encoders(0);
  systick_start(1000u);
  while (!g_done)
    wait_for_interrupt();
  systick_stop();

  print("ticks replayed: ", golden::kTicks);
  print("ticks with bit-identical torques: ", g_result.bit_equal);
  print("ticks with torque mismatch: ", g_result.torque_mismatch);
  print("ticks with status mismatch: ", g_result.status_mismatch);
  if (g_result.first_bad != 0xFFFFFFFFu)
    print("first mismatching tick: ", g_result.first_bad);
#if defined(FFDRIVE_VARIANT_FIXED)
  print("fixed-point saturation events: ", fixed::saturation_counters().total());
#else
  print("max relative torque difference [1e-9]: ",
        static_cast<std::uint32_t>(g_result.max_rel * 1e9f));
#endif
  for (int m = 0; m < control::kNumMethods; ++m) {
    const char* name = control::to_string(static_cast<control::Method>(m));
    char label[64];
    char* p = label;
    for (const char* s = "icount "; *s != '\0'; ++s)
      *p++ = *s;
    for (const char* s = name; *s != '\0'; ++s)
      *p++ = *s;
    *p++ = ' ';
    *p = '\0';
    const std::uint32_t t = g_result.ticks[m];
    const std::uint64_t mean = t == 0u ? 0u : g_result.cycles[m] * kInstructionsPerSysTickCount / t;
    print(label, static_cast<std::uint32_t>(mean));
    p = label;
    for (const char* s = "icount_max "; *s != '\0'; ++s)
      *p++ = *s;
    for (const char* s = name; *s != '\0'; ++s)
      *p++ = *s;
    *p++ = ' ';
    *p = '\0';
    print(label, g_result.max_cycles[m] * kInstructionsPerSysTickCount);
    p = label;
    for (const char* s = "tracking ticks "; *s != '\0'; ++s)
      *p++ = *s;
    for (const char* s = name; *s != '\0'; ++s)
      *p++ = *s;
    *p++ = ' ';
    *p = '\0';
    print(label, t);
  }
  print("stack used [bytes]: ", ffdrive::target::stack_used_bytes());
  const bool ok = g_result.torque_mismatch == 0u && g_result.status_mismatch == 0u;
  semihost_write(ok ? "PASS\n" : "FAIL\n");
  return ok ? 0 : 1;
}
