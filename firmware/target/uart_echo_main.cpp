// UART echo image: the board's CAN port over its UART (node::SerialCanPort on the interrupt-
// driven CMSDK UART0, hal/target/mps2/uart.hpp) answers every frame it receives with the same
// frame, identifier + 1 (modulo 0x800): the answer proves the frame was decoded and encoded on
// the board, not looped back as bytes. A classic frame with identifier 0x7FF and no payload ends
// the run: the image waits until its answers are out, prints its counters through semihosting
// and exits (PASS when the UART saw no overrun). tests/target/uart_echo.py drives it under QEMU
// (the image does nothing useful with `-serial null`: it waits for frames).

#include <cstdint>

#include "ffdrive/node/serial_can_port.hpp"
#include "mps2.hpp"
#include "uart.hpp"

namespace {

using ffdrive::target::kUart0TxIrq;
using Uart = ffdrive::target::CmsdkUart<1024, 1024>;

Uart g_uart(ffdrive::target::kUart0Base, ffdrive::target::kUart0RxIrq, kUart0TxIrq,
            &ffdrive::target::pend_irq<kUart0TxIrq>);

constexpr std::uint32_t kStopId = 0x7FF;

void append(char*& p, const char* s) {
  while (*s != '\0')
    *p++ = *s++;
}
void field(char*& p, const char* name, std::uint32_t value) {
  append(p, name);
  p = ffdrive::target::format_u32(p, value);
}

}  // namespace

extern "C" void ISR_SysTick() {}
extern "C" void ISR_Uart0Rx() {
  g_uart.on_rx_interrupt();
}
extern "C" void ISR_Uart0Tx() {
  g_uart.on_tx_interrupt();
}

int main() {
  using namespace ffdrive;
  target::semihost_write("ffdrive uart echo image\n");
  node::SerialCanPort port(g_uart.stream());
  g_uart.start(115'200u);
  std::uint32_t echoed = 0, full = 0;
  for (;;) {
    hal::CanFrame f;
    const hal::CanStatus st = port.receive(f);
    if (st == hal::CanStatus::kWouldBlock) {
      // The RX interrupt wakes the loop; bytes already queued are read at once.
      target::sleep_unless([] { return g_uart.stream().rx_pending(); });
      continue;
    }
    if (st != hal::CanStatus::kOk)
      continue;
    if (f.id == kStopId && !f.fd && f.len == 0)
      break;
    f.id = (f.id + 1u) & 0x7FFu;
    // The host reads as fast as it can; a full TX ring only waits for the TX interrupt.
    while (port.send(f) == hal::CanStatus::kBufferFull) {
      ++full;
      target::sleep_unless(
          [] { return g_uart.stream().tx_space() >= node::kSerialMaxEncodedBytes; });
    }
    ++echoed;
  }
  while (!g_uart.tx_idle())
    target::sleep_unless([] { return g_uart.tx_idle(); });
  const target::UartStats u = g_uart.stats();
  const node::SerialDecodeStats& d = port.rx_stats();
  char line[320];
  char* p = line;
  field(p, "uart-echo: echoed=", echoed);
  field(p, " tx_full_waits=", full);
  field(p, " frames=", d.frames);
  field(p, " truncated=", d.truncated);
  field(p, " bad_length=", d.bad_length);
  field(p, " bad_fd_length=", d.bad_fd_length);
  field(p, " bad_header=", d.bad_header);
  field(p, " overlong=", d.overlong);
  field(p, " bad_check=", d.bad_check);
  field(p, " garbage_bytes=", d.garbage_bytes);
  field(p, " rx_bytes=", u.rx_bytes);
  field(p, " tx_bytes=", u.tx_bytes);
  field(p, " rx_overruns=", u.rx_overruns);
  field(p, " tx_overruns=", u.tx_overruns);
  field(p, " rx_lost=", g_uart.stream().rx_lost());
  append(p, "\n");
  *p = '\0';
  target::semihost_write(line);
  const bool ok = u.rx_overruns == 0 && u.tx_overruns == 0 && g_uart.stream().rx_lost() == 0;
  g_uart.stop();
  target::semihost_write(ok ? "PASS\n" : "FAIL\n");
  return ok ? 0 : 1;
}
