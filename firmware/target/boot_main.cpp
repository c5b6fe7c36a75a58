// First image: boots, runs the 1 ms SysTick interrupt for a fixed number of ticks, prints the
// count through semihosting and exits with a status. Proves startup, vector table, interrupts,
// the FPU (M4F) and the exit path before the controller tick is wired in.

#include <cstdint>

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
  const bool ok = g_ticks == kTicksToRun;
  semihost_write(ok ? "PASS\n" : "FAIL\n");
  return ok ? 0 : 1;
}
