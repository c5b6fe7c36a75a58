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

// CMSDK APB timer 0 (0x40000000), free-running as a 32-bit time base: counts down at the 25 MHz
// peripheral clock from 0xFFFFFFFF and reloads there (every 171.8 s). A duration is the
// difference of two readings modulo 2^32, whatever SysTick did meanwhile: no flag to race with.
inline constexpr std::uint32_t kTimer0Base = 0x40000000u;
inline void free_timer_start() {
  reg(kTimer0Base + 0x0u) = 0u;           // CTRL: stop
  reg(kTimer0Base + 0x8u) = 0xFFFFFFFFu;  // RELOAD
  reg(kTimer0Base + 0x4u) = 0xFFFFFFFFu;  // VALUE
  reg(kTimer0Base + 0x0u) = 1u;           // CTRL: enable, no interrupt, internal clock
}
inline std::uint32_t free_timer_value() {
  return reg(kTimer0Base + 0x4u);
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

// Stack high-water mark: paint the stack below the caller's frame at the start of main, count
// the words still painted after the run (mps2.ld's _stack_limit .. _stack_top).
extern "C" std::uint32_t _stack_limit, _stack_top;
inline constexpr std::uint32_t kStackPaint = 0xC0FFEE11u;
inline void paint_stack() {
  std::uint32_t* sp;
  __asm volatile("mov %0, sp" : "=r"(sp));
  for (std::uint32_t* w = &_stack_limit; w < sp - 16; ++w)
    *w = kStackPaint;
}
inline std::uint32_t stack_used_bytes() {
  const std::uint32_t* w = &_stack_limit;
  while (w < &_stack_top && *w == kStackPaint)
    ++w;
  return static_cast<std::uint32_t>(reinterpret_cast<const char*>(&_stack_top) -
                                    reinterpret_cast<const char*>(w));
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
