#pragma once
// The MCU side of the 1 ms path (a TickHal) for the MPS2 images. On a real drive board the
// encoder and torque registers are the current-loop FPGA/SPI interface; on QEMU they are a RAM
// block, which is what the golden-vector replay writes and reads. The cycle counter is SysTick
// (the DWT cycle counter reads 0 under QEMU, docs/target.md): counting down from the reload value
// on the 25 MHz core clock, extended to a free-running up-counter here.

#include <cstdint>

#include "ffdrive/hal/hal.hpp"
#include "mps2.hpp"

namespace ffdrive::target {

// The drive registers as the firmware sees them.
struct DriveRegisters {
  volatile std::uint32_t encoder_raw[kNumJoints];
  volatile std::uint32_t encoder_status;  // 0 = all reads valid
  volatile float motor_torque_Nm[kNumJoints];
  volatile std::uint32_t power_stage;
};

class TargetHal {
 public:
  explicit TargetHal(DriveRegisters& regs) : regs_(regs) {}

  bool read_encoders(hal::EncoderRaw& raw) {
    for (std::size_t j = 0; j < kNumJoints; ++j)
      raw[j] = regs_.encoder_raw[j];
    return regs_.encoder_status == 0u;
  }
  void write_motor_torque(const hal::MotorTorque& torque) {
    for (std::size_t j = 0; j < kNumJoints; ++j)
      regs_.motor_torque_Nm[j] = torque[j];
  }
  void set_power_stage(bool on) { regs_.power_stage = on ? 1u : 0u; }

  // Core cycles since SysTick started, assuming the caller samples at least once per period
  // (the tick does, many times): reload − current value, plus whole periods seen so far.
  std::uint32_t cycle_count() {
    const std::uint32_t reload = reg(kSystRvr) + 1u;
    const std::uint32_t value = systick_value();
    const std::uint32_t in_period = reload - value;
    if (in_period < last_in_period_)
      base_ += reload;  // the counter reloaded since last read
    last_in_period_ = in_period;
    return base_ + in_period;
  }

 private:
  DriveRegisters& regs_;
  std::uint32_t base_ = 0;
  std::uint32_t last_in_period_ = 0;
};
static_assert(hal::TickHal<TargetHal>);

}  // namespace ffdrive::target
