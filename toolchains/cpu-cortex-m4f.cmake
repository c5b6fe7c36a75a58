# Cortex-M4 with single-precision FPU, hard-float ABI: the float firmware variant (QEMU mps2-an386).
set(FFDRIVE_CPU_FLAGS "-mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard")
set(FFDRIVE_QEMU_MACHINE "mps2-an386")
set(FFDRIVE_SCALAR_VARIANT "float")
