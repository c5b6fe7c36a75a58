// Reset handler and vector table for the MPS2 boards (Cortex-M3 / Cortex-M4F).
// Copies .data, zeroes .bss, enables the FPU where there is one, runs constructors, calls main,
// and reports main's status to the debugger through semihosting.

#include <cstdint>
#include <cstring>

#include "mps2.hpp"

extern "C" {
extern std::uint32_t _data_load, _data_start, _data_end, _bss_start, _bss_end, _stack_top;
extern void (*__preinit_array_start[])();
extern void (*__preinit_array_end[])();
extern void (*__init_array_start[])();
extern void (*__init_array_end[])();
int main();
void Reset_Handler();
void Default_Handler();
void ISR_SysTick();
// UART0's handlers (hal/target/mps2/uart.hpp): an image that drives the UART defines them; in
// the others they are Default_Handler itself (and UART0's interrupts are never enabled there).
void ISR_Uart0Rx() __attribute__((weak, alias("Default_Handler")));
void ISR_Uart0Tx() __attribute__((weak, alias("Default_Handler")));
// Nothing runs at exit: _init/_fini exist because newlib's pieces reference them.
void _init() {}
void _fini() {}
}

namespace {
void FaultHandler() {
  ffdrive::target::semihost_write("FATAL: hard fault\n");
  ffdrive::target::semihost_exit(false);
}
}  // namespace

extern "C" void Default_Handler() {
  ffdrive::target::semihost_write("FATAL: unexpected interrupt\n");
  ffdrive::target::semihost_exit(false);
}

extern "C" void Reset_Handler() {
  std::memcpy(&_data_start, &_data_load,
              static_cast<std::size_t>(reinterpret_cast<char*>(&_data_end) -
                                       reinterpret_cast<char*>(&_data_start)));
  std::memset(&_bss_start, 0,
              static_cast<std::size_t>(reinterpret_cast<char*>(&_bss_end) -
                                       reinterpret_cast<char*>(&_bss_start)));
#if defined(__ARM_FP)
  // CPACR: full access to CP10/CP11 before the first floating-point instruction.
  ffdrive::target::reg(0xE000ED88u) |= (0xFu << 20);
  __asm volatile("dsb\n isb" ::: "memory");
#endif
  for (auto* f = __preinit_array_start; f != __preinit_array_end; ++f)
    (*f)();
  for (auto* f = __init_array_start; f != __init_array_end; ++f)
    (*f)();
  const int status = main();
  ffdrive::target::semihost_exit(status == 0);
}

using Vector = void (*)();

// Cortex-M vector table: initial SP, then the system exceptions, then a few external IRQs.
extern "C" __attribute__((section(".isr_vector"), used)) const Vector g_vectors[16 + 32] = {
    reinterpret_cast<Vector>(&_stack_top), Reset_Handler,
    FaultHandler,  // NMI
    FaultHandler,  // HardFault
    FaultHandler,  // MemManage
    FaultHandler,  // BusFault
    FaultHandler,  // UsageFault
    nullptr, nullptr, nullptr, nullptr,
    Default_Handler,  // SVCall
    Default_Handler,  // DebugMonitor
    nullptr,
    Default_Handler,  // PendSV
    ISR_SysTick,
    // External interrupts: UART0 RX (IRQ 0) and TX (IRQ 1) on AN385/AN386; the others (timers,
    // the other UARTs, the UART overrun IRQ 12) are not used and land on Default_Handler.
    ISR_Uart0Rx, ISR_Uart0Tx, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler};
