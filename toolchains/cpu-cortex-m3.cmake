# Cortex-M3, no FPU: the fixed-point firmware variant (QEMU mps2-an385).
set(FFDRIVE_CPU_FLAGS "-mcpu=cortex-m3 -mthumb -mfloat-abi=soft")
set(FFDRIVE_QEMU_MACHINE "mps2-an385")
set(FFDRIVE_SCALAR_VARIANT "fixed")
