#pragma once
// The MPS2 board's UART (ARM CMSDK APB UART, Cortex-M System Design Kit TRM, ARM DDI 0479),
// interrupt-driven, under a node::RingByteStream: the RX interrupt moves received bytes into the
// RX ring, the TX interrupt moves queued bytes out of the TX ring. With node::SerialCanPort on
// top this is the board's CAN port (QEMU's MPS2 boards have no CAN controller; a host bridge
// carries the frames to SocketCAN, docs/hil.md).
//
// The UART has a one-byte buffer each way and its interrupt status bits latch (write 1 to
// clear). Each handler clears its bit first and then works: a byte that arrives, or finishes
// going out, after the clear raises the bit again, so no event is lost between the last look at
// STATE and the return. The TX interrupt fires only when a byte has gone out (TXFULL 1 -> 0):
// an idle transmitter is started by pending the TX interrupt in the NVIC (the stream's kick),
// so only the handler ever writes DATA.
//
// On AN385 (M3) and AN386 (M4F), UART0 is at 0x40004000 with RX on IRQ 0 and TX on IRQ 1 (the
// overrun interrupts of UART0..2 share IRQ 12 and stay disabled: overruns are counted from
// STATE in the RX handler). Target only.

#include <atomic>
#include <cstddef>
#include <cstdint>

#include "ffdrive/node/serial_can_port.hpp"
#include "mps2.hpp"

namespace ffdrive::target {

inline constexpr std::uint32_t kUart0Base = 0x40004000u;
inline constexpr std::uint32_t kUart0RxIrq = 0;
inline constexpr std::uint32_t kUart0TxIrq = 1;

// CMSDK APB UART registers (offsets) and bits.
inline constexpr std::uint32_t kUartData = 0x00u;
inline constexpr std::uint32_t kUartState = 0x04u;
inline constexpr std::uint32_t kUartCtrl = 0x08u;
inline constexpr std::uint32_t kUartIntStatus = 0x0Cu;  // reads status, write 1 to clear
inline constexpr std::uint32_t kUartBaudDiv = 0x10u;
inline constexpr std::uint32_t kStateTxFull = 1u << 0;
inline constexpr std::uint32_t kStateRxFull = 1u << 1;
inline constexpr std::uint32_t kStateTxOverrun = 1u << 2;  // write 1 to clear
inline constexpr std::uint32_t kStateRxOverrun = 1u << 3;  // write 1 to clear
inline constexpr std::uint32_t kCtrlTxEnable = 1u << 0;
inline constexpr std::uint32_t kCtrlRxEnable = 1u << 1;
inline constexpr std::uint32_t kCtrlTxIntEnable = 1u << 2;
inline constexpr std::uint32_t kCtrlRxIntEnable = 1u << 3;
inline constexpr std::uint32_t kIntTx = 1u << 0;
inline constexpr std::uint32_t kIntRx = 1u << 1;
inline constexpr std::uint32_t kMinBaudDiv = 16;  // the TRM's smallest divider

// NVIC (ARMv7-M ARM B3.4): set-enable, clear-enable, set-pending, priority bytes.
inline constexpr std::uint32_t kNvicIser = 0xE000E100u;
inline constexpr std::uint32_t kNvicIcer = 0xE000E180u;
inline constexpr std::uint32_t kNvicIspr = 0xE000E200u;
inline constexpr std::uint32_t kNvicIpr = 0xE000E400u;

inline void nvic_enable(std::uint32_t irq) {
  reg(kNvicIser + 4u * (irq / 32u)) = 1u << (irq % 32u);
}
inline void nvic_disable(std::uint32_t irq) {
  reg(kNvicIcer + 4u * (irq / 32u)) = 1u << (irq % 32u);
  __asm volatile("dsb\n isb" ::: "memory");
}
inline void nvic_set_pending(std::uint32_t irq) {
  reg(kNvicIspr + 4u * (irq / 32u)) = 1u << (irq % 32u);
}
// Priority byte of an external interrupt (0 most urgent; SysTick stays at 0).
inline void nvic_set_priority(std::uint32_t irq, std::uint8_t priority) {
  *reinterpret_cast<volatile std::uint8_t*>(kNvicIpr + irq) = priority;
}

// A stream kick for RingByteStream: pends interrupt `Irq` (the UART's TX interrupt).
template <std::uint32_t Irq>
void pend_irq() {
  nvic_set_pending(Irq);
}

struct UartStats {
  std::uint32_t rx_bytes = 0;     // bytes read from DATA
  std::uint32_t tx_bytes = 0;     // bytes written to DATA
  std::uint32_t rx_overruns = 0;  // STATE said a byte arrived before the previous was read
  std::uint32_t tx_overruns = 0;  // a write to DATA while full (a driver bug if ever non-zero)
};

template <std::size_t RxBytes, std::size_t TxBytes>
class CmsdkUart {
 public:
  using Stream = node::RingByteStream<RxBytes, TxBytes>;
  // Bytes moved per interrupt at most: the handler stays short; what is left raises the
  // interrupt again (the status bit is set again by the next byte in or out).
  static constexpr std::uint32_t kMaxBytesPerInterrupt = 16;
  // Below SysTick (priority 0): the control tick preempts the UART handlers, never the reverse.
  static constexpr std::uint8_t kIrqPriority = 0x80;

  // `kick` pends `tx_irq`: pass pend_irq<tx_irq>.
  CmsdkUart(std::uint32_t base, std::uint32_t rx_irq, std::uint32_t tx_irq,
            typename Stream::Kick kick)
      : base_(base), rx_irq_(rx_irq), tx_irq_(tx_irq), stream_(kick) {}

  // 8N1 at `baud_Hz` (QEMU does not pace the bytes by it; a board does), both directions with
  // their interrupts.
  void start(std::uint32_t baud_Hz) {
    std::uint32_t div = kCoreClock_Hz / baud_Hz;
    if (div < kMinBaudDiv)
      div = kMinBaudDiv;
    reg(base_ + kUartBaudDiv) = div;
    reg(base_ + kUartIntStatus) = kIntTx | kIntRx;
    reg(base_ + kUartState) = kStateTxOverrun | kStateRxOverrun;
    nvic_set_priority(rx_irq_, kIrqPriority);
    nvic_set_priority(tx_irq_, kIrqPriority);
    reg(base_ + kUartCtrl) = kCtrlTxEnable | kCtrlRxEnable | kCtrlTxIntEnable | kCtrlRxIntEnable;
    nvic_enable(rx_irq_);
    nvic_enable(tx_irq_);
    nvic_set_pending(tx_irq_);  // anything queued before start goes out now
  }
  void stop() {
    nvic_disable(rx_irq_);
    nvic_disable(tx_irq_);
    reg(base_ + kUartCtrl) = 0u;
  }

  // Nothing queued and the last byte gone out of the UART's buffer.
  bool tx_idle() const {
    return !stream_.tx_pending() && (reg(base_ + kUartState) & kStateTxFull) == 0u;
  }

  Stream& stream() { return stream_; }
  const Stream& stream() const { return stream_; }

  // From the UART's RX interrupt handler only.
  void on_rx_interrupt() {
    reg(base_ + kUartIntStatus) = kIntRx;
    const std::uint32_t state = reg(base_ + kUartState);
    if ((state & kStateRxOverrun) != 0u) {
      bump(rx_overruns_);
      reg(base_ + kUartState) = kStateRxOverrun;
    }
    for (std::uint32_t i = 0;
         i < kMaxBytesPerInterrupt && (reg(base_ + kUartState) & kStateRxFull) != 0u; ++i) {
      const auto byte = static_cast<std::uint8_t>(reg(base_ + kUartData) & 0xFFu);
      bump(rx_bytes_);
      stream_.rx_push(byte);  // a full ring counts the loss itself (rx_lost)
    }
  }

  // From the UART's TX interrupt handler only (pended by the kick when idle).
  void on_tx_interrupt() {
    reg(base_ + kUartIntStatus) = kIntTx;
    std::uint8_t byte = 0;
    for (std::uint32_t i = 0;
         i < kMaxBytesPerInterrupt && (reg(base_ + kUartState) & kStateTxFull) == 0u &&
         stream_.tx_pop(byte);
         ++i) {
      reg(base_ + kUartData) = byte;
      bump(tx_bytes_);
    }
    if ((reg(base_ + kUartState) & kStateTxOverrun) != 0u) {
      bump(tx_overruns_);
      reg(base_ + kUartState) = kStateTxOverrun;
    }
  }

  // A snapshot, from any context.
  UartStats stats() const {
    UartStats s;
    s.rx_bytes = rx_bytes_.load(std::memory_order_relaxed);
    s.tx_bytes = tx_bytes_.load(std::memory_order_relaxed);
    s.rx_overruns = rx_overruns_.load(std::memory_order_relaxed);
    s.tx_overruns = tx_overruns_.load(std::memory_order_relaxed);
    return s;
  }

 private:
  // One writer (the handler): a relaxed load and store, no read-modify-write instruction needed.
  static void bump(std::atomic<std::uint32_t>& c) {
    c.store(c.load(std::memory_order_relaxed) + 1u, std::memory_order_relaxed);
  }

  std::uint32_t base_;
  std::uint32_t rx_irq_;
  std::uint32_t tx_irq_;
  Stream stream_;
  std::atomic<std::uint32_t> rx_bytes_{0}, tx_bytes_{0}, rx_overruns_{0}, tx_overruns_{0};
};

}  // namespace ffdrive::target
