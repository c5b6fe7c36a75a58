#pragma once
// Board support for QEMU's MPS2 images (AN385 Cortex-M3, AN386 Cortex-M4F): memory-mapped
// registers, the SysTick tick source and ARM semihosting for the log and the exit status.
// Target only: nothing here is included by the core.

#include <cstdint>

namespace ffdrive::target {

inline volatile std::uint32_t& reg(std::uint32_t address) {
  return *reinterpret_cast<volatile std::uint32_t*>(address);
}

// The MPS2 FPGA images clock the core at 25 MHz (QEMU models the same SYSCLK).
inline constexpr std::uint32_t kCoreClock_Hz = 25'000'000u;

// SysTick, ARMv7-M ARM B3.3.
inline constexpr std::uint32_t kSystCsr = 0xE000E010u;
inline constexpr std::uint32_t kSystRvr = 0xE000E014u;
inline constexpr std::uint32_t kSystCvr = 0xE000E018u;

// Starts SysTick on the processor clock with its interrupt, one period of `period_us`.
inline void systick_start(std::uint32_t period_us) {
  reg(kSystRvr) = kCoreClock_Hz / 1'000'000u * period_us - 1u;
  reg(kSystCvr) = 0u;
  reg(kSystCsr) = 0x7u;  // ENABLE | TICKINT | CLKSOURCE=processor
}
inline void systick_stop() {
  reg(kSystCsr) = 0u;
}
inline std::uint32_t systick_value() {
  return reg(kSystCvr);
}

inline void wait_for_interrupt() {
  __asm volatile("wfi" ::: "memory");
}

// Sleeps until an interrupt unless `ready()` already holds, without the race of testing and
// then sleeping: with interrupts masked an interrupt that comes after the test stays pending and
// wakes the wfi at once (ARMv7-M: a pending interrupt wakes WFI even when PRIMASK masks it); it
// is taken when the mask is lifted.
template <typename Ready>
inline void sleep_unless(Ready ready) {
  __asm volatile("cpsid i" ::: "memory");
  if (!ready())
    __asm volatile("wfi" ::: "memory");
  __asm volatile("cpsie i" ::: "memory");
}

// ARM semihosting: operation in r0, argument in r1, `bkpt 0xAB` on M-profile.
inline std::uint32_t semihost_call(std::uint32_t op, const void* arg) {
  register std::uint32_t r0 __asm("r0") = op;
  register const void* r1 __asm("r1") = arg;
  __asm volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
  return r0;
}

inline void semihost_write(const char* text) {
  semihost_call(0x04u, text);
}  // SYS_WRITE0

// SYS_EXIT_EXTENDED with ADP_Stopped_ApplicationExit carries an exit code (QEMU returns it).
[[noreturn]] inline void semihost_exit(bool success) {
  const std::uint32_t block[2] = {0x20026u, success ? 0u : 1u};
  semihost_call(0x20u, block);
  for (;;) {
  }
}

// Decimal formatting without printf (newlib's printf would pull in malloc).
inline char* format_u32(char* out, std::uint32_t value) {
  char digits[10];
  int n = 0;
  do {
    digits[n++] = static_cast<char>('0' + value % 10u);
    value /= 10u;
  } while (value != 0u);
  while (n > 0)
    *out++ = digits[--n];
  *out = '\0';
  return out;
}

inline char* format_i32(char* out, std::int32_t value) {
  if (value < 0) {
    *out++ = '-';
    return format_u32(out, 0u - static_cast<std::uint32_t>(value));
  }
  return format_u32(out, static_cast<std::uint32_t>(value));
}

}  // namespace ffdrive::target
