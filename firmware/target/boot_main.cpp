// Boot image: validates the dynamic-parameter file compiled into the image (the same parser
// and checks as a file read from storage: CRC, versions, robot identity, plausibility) and the
// description's DH table against the structure the RNEA is compiled for, runs the 1
// ms SysTick interrupt for a fixed number of ticks, prints through semihosting and exits with a
// status. Proves startup, vector table, interrupts, the FPU (M4F) and the exit path.

#include <cstdint>

#include "ffdrive/params/compiled_params.hpp"
#include "ffdrive/params/param_file.hpp"
#include "ffdrive/robot/description.hpp"
#include "ffdrive/robot/dh_structure.hpp"
#include "ffdrive/version.hpp"
#include "mps2.hpp"

namespace {
volatile std::uint32_t g_ticks = 0;
constexpr std::uint32_t kTicksToRun = 100;
}  // namespace

extern "C" void ISR_SysTick() {
  g_ticks = g_ticks + 1u;
}

int main() {
  using namespace ffdrive::target;
  semihost_write("ffdrive boot image\n");
  // The identified parameters compiled in (params/compiled_params.hpp, `ffdrive-ident header`).
  ffdrive::params::ParamSet params;
  ffdrive::params::ParamDetail why;
  const ffdrive::params::ParamError pe = ffdrive::params::parse_param_file(
      ffdrive::params::kCompiledParamFile, ffdrive::params::kFileSize,
      ffdrive::params::identity_of(ffdrive::robot::nominal()), params, &why);
  char message[160];  // the loader's message: "ok", or the rule and the link it names
  ffdrive::params::describe(why, message, sizeof message);
  semihost_write("compiled parameters: ");
  semihost_write(message);
  semihost_write("\n");
  // The RNEA is compiled for the arm's DH structure (robot/dh_structure.hpp): checked here, at
  // boot, against the description the image carries.
  const ffdrive::robot::DhCheck dh = ffdrive::robot::check_dh_structure(ffdrive::robot::nominal());
  semihost_write("DH structure: ");
  semihost_write(ffdrive::robot::to_string(dh.error));
  semihost_write("\n");
  systick_start(1000u);
  while (g_ticks < kTicksToRun)
    wait_for_interrupt();
  systick_stop();

  char line[64];
  char* p = line;
  for (const char* s = "ticks: "; *s != '\0'; ++s)
    *p++ = *s;
  p = format_u32(p, g_ticks);
  *p++ = '\n';
  *p = '\0';
  semihost_write(line);
  const bool ok = g_ticks == kTicksToRun && pe == ffdrive::params::ParamError::kOk &&
                  dh.error == ffdrive::robot::DhError::kOk;
  semihost_write(ok ? "PASS\n" : "FAIL\n");
  return ok ? 0 : 1;
}
