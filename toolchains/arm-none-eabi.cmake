# Cross toolchain for the drive MCU: GNU Arm Embedded (Debian gcc-arm-none-eabi) with newlib.
# The core is chosen with FFDRIVE_CPU (cortex-m4f | cortex-m3); its flags live in cpu-<core>.cmake.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
set(CMAKE_ASM_COMPILER arm-none-eabi-gcc)
set(CMAKE_OBJCOPY arm-none-eabi-objcopy CACHE FILEPATH "")
set(CMAKE_SIZE arm-none-eabi-size CACHE FILEPATH "")
set(CMAKE_NM arm-none-eabi-nm CACHE FILEPATH "")

# A bare-metal compiler cannot link a test executable without startup code.
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

set(FFDRIVE_CPU "cortex-m4f" CACHE STRING "Target core: cortex-m4f or cortex-m3")
set_property(CACHE FFDRIVE_CPU PROPERTY STRINGS cortex-m4f cortex-m3)
include(${CMAKE_CURRENT_LIST_DIR}/cpu-${FFDRIVE_CPU}.cmake)

set(CMAKE_C_FLAGS_INIT "${FFDRIVE_CPU_FLAGS} -ffunction-sections -fdata-sections")
set(CMAKE_CXX_FLAGS_INIT "${FFDRIVE_CPU_FLAGS} -ffunction-sections -fdata-sections")
set(CMAKE_ASM_FLAGS_INIT "${FFDRIVE_CPU_FLAGS}")
set(CMAKE_EXE_LINKER_FLAGS_INIT "${FFDRIVE_CPU_FLAGS} -Wl,--gc-sections -nostartfiles --specs=nano.specs --specs=nosys.specs")

# Libraries and headers come from the newlib sysroot only; programs from the host.
set(CMAKE_FIND_ROOT_PATH /usr/lib/arm-none-eabi)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
