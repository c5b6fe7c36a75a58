#pragma once
// In-process TickHal for the simulator and tests: the plant side writes the encoder registers
// and reads the torque registers between ticks; the firmware side sees a TickHal. Single
// thread (lockstep): no synchronisation needed.

#include "ffdrive/hal/hal.hpp"

namespace ffdrive::hal {

struct InProcessHal {
  // Plant side.
  EncoderRaw encoder_raw{};
  bool encoder_read_ok = true;
  MotorTorque motor_torque_Nm{};
  bool power_stage_on = false;
  std::uint32_t cycles = 0;  // advanced by the caller (a fake clock for stage timers)

  // Firmware side (TickHal).
  bool read_encoders(EncoderRaw& raw) {
    raw = encoder_raw;
    return encoder_read_ok;
  }
  void write_motor_torque(const MotorTorque& torque) { motor_torque_Nm = torque; }
  void set_power_stage(bool on) { power_stage_on = on; }
  std::uint32_t cycle_count() { return cycles; }
};
static_assert(TickHal<InProcessHal>);

}  // namespace ffdrive::hal
