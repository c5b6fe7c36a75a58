# Firmware images for the drive MCU, run under QEMU's MPS2 boards.
find_program(FFDRIVE_QEMU qemu-system-arm REQUIRED)

add_library(ffdrive_board OBJECT mps2/startup.cpp)
target_include_directories(ffdrive_board PUBLIC ${PROJECT_SOURCE_DIR}/hal/target/mps2
                                                ${PROJECT_SOURCE_DIR}/hal/include)
target_link_libraries(ffdrive_board PUBLIC ffdrive_core)
ffdrive_strict_warnings(ffdrive_board)
ffdrive_core_flags(ffdrive_board)

set(FFDRIVE_LINKER_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/mps2/mps2.ld)

# ffdrive_add_image(<name> SOURCES ... [NO_RUN]): an ELF image, its size printed after the
# build, a `target` test that runs it under QEMU (not with NO_RUN: the image needs a peer, its
# test is its own) and a `target` test that its link has no heap.
function(ffdrive_add_image name)
  cmake_parse_arguments(IMG "NO_RUN" "" "SOURCES" ${ARGN})
  add_executable(${name} ${IMG_SOURCES} $<TARGET_OBJECTS:ffdrive_board>)
  set_target_properties(${name} PROPERTIES SUFFIX ".elf")
  target_link_libraries(${name} PRIVATE ffdrive_board ffdrive_core)
  target_link_options(${name} PRIVATE -T${FFDRIVE_LINKER_SCRIPT} -Wl,-Map=${name}.map)
  set_target_properties(${name} PROPERTIES LINK_DEPENDS ${FFDRIVE_LINKER_SCRIPT})
  ffdrive_strict_warnings(${name})
  ffdrive_core_flags(${name})
  add_custom_command(TARGET ${name} POST_BUILD COMMAND ${CMAKE_SIZE} $<TARGET_FILE:${name}>
                     VERBATIM)
  if(NOT IMG_NO_RUN)
    add_test(NAME ${FFDRIVE_TEST_PREFIX}${name}.qemu
             COMMAND ${PROJECT_SOURCE_DIR}/scripts/run-qemu.sh ${FFDRIVE_QEMU_MACHINE}
                     $<TARGET_FILE:${name}>)
    set_tests_properties(${FFDRIVE_TEST_PREFIX}${name}.qemu PROPERTIES LABELS target TIMEOUT 300)
  endif()
  add_test(NAME ${FFDRIVE_TEST_PREFIX}${name}.no_heap
           COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-no-heap.sh ${CMAKE_NM}
                   $<TARGET_FILE:${name}>)
  set_tests_properties(${FFDRIVE_TEST_PREFIX}${name}.no_heap PROPERTIES LABELS target)
endfunction()

ffdrive_add_image(ffdrive_boot SOURCES boot_main.cpp)

# The CAN node image: node::Firmware (controller, queue feeder, CAN node) in the SysTick
# interrupt against a loopback drive; its no_heap test covers the node's code.
ffdrive_add_image(ffdrive_node SOURCES node_main.cpp)
target_link_libraries(ffdrive_node PRIVATE ffdrive_node_core)
if(FFDRIVE_SCALAR_VARIANT STREQUAL "fixed")
  target_compile_definitions(ffdrive_node PRIVATE FFDRIVE_VARIANT_FIXED)
endif()
# robot::nominal() is built in main before SysTick starts (as in the replay image).
target_compile_options(ffdrive_node PRIVATE -fno-threadsafe-statics)

# The UART echo image: the board's CAN port over UART0 (node::SerialCanPort on the interrupt-
# driven CMSDK UART driver, hal/target/mps2/uart.hpp) answers each frame with identifier + 1.
# Its test drives it through QEMU's serial chardev on a Unix socket with an independent Python
# encoder and decoder of the framing (tests/target/uart_echo.py).
ffdrive_add_image(ffdrive_uart_echo SOURCES uart_echo_main.cpp NO_RUN)
target_link_libraries(ffdrive_uart_echo PRIVATE ffdrive_node_core)
find_package(Python3 COMPONENTS Interpreter)
if(Python3_FOUND)
  add_test(NAME ${FFDRIVE_TEST_PREFIX}ffdrive_uart_echo.qemu
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/tests/target/uart_echo.py
                   ${FFDRIVE_QEMU} ${FFDRIVE_QEMU_MACHINE} $<TARGET_FILE:ffdrive_uart_echo>)
  set_tests_properties(${FFDRIVE_TEST_PREFIX}ffdrive_uart_echo.qemu PROPERTIES LABELS target
                                                                               TIMEOUT 300)
endif()

# ---- Golden-vector replay --------------------------------------------------------------------
# The generator is a host program: the cross build compiles it with the host compiler and runs
# it at build time, so the vectors always match the current core and nothing large is committed.
find_program(FFDRIVE_HOST_CXX NAMES g++ c++ NO_CMAKE_FIND_ROOT_PATH REQUIRED)
file(GLOB_RECURSE FFDRIVE_CORE_HEADERS CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/firmware/include/*.hpp)
# ffdrive_host_tool(<exe> SOURCES ... [FLAGS ...] [DEPENDS ...] COMMENT text): a host program the
# cross build compiles with the host compiler (core and host_sim headers, Eigen) and runs at
# build time to generate a header; it is rebuilt when a core header changes.
function(ffdrive_host_tool exe)
  cmake_parse_arguments(T "" "COMMENT" "SOURCES;FLAGS;DEPENDS" ${ARGN})
  add_custom_command(
    OUTPUT ${exe}
    COMMAND ${FFDRIVE_HOST_CXX} -std=c++20 -O2 -DEIGEN_MAX_STATIC_ALIGN_BYTES=0
            -DEIGEN_DONT_VECTORIZE ${T_FLAGS} -I${PROJECT_SOURCE_DIR}/firmware/include
            -I${PROJECT_SOURCE_DIR}/host_sim/include -isystem ${FFDRIVE_EIGEN_DIR} ${T_SOURCES}
            -o ${exe}
    DEPENDS ${T_SOURCES} ${T_DEPENDS} ${FFDRIVE_CORE_HEADERS}
    COMMENT "${T_COMMENT}"
    VERBATIM)
endfunction()
set(FFDRIVE_GOLDEN_GEN_SRC ${PROJECT_SOURCE_DIR}/tests/target/golden_gen.cpp)
set(FFDRIVE_GOLDEN_GEN ${CMAKE_CURRENT_BINARY_DIR}/golden_gen)
set(FFDRIVE_GOLDEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/golden)
ffdrive_host_tool(${FFDRIVE_GOLDEN_GEN} SOURCES ${FFDRIVE_GOLDEN_GEN_SRC}
                  FLAGS -I${CMAKE_CURRENT_SOURCE_DIR}
                  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/replay.hpp
                          ${PROJECT_SOURCE_DIR}/host_sim/include/ffdrive/sim/rigid_plant.hpp
                  COMMENT "Golden vectors: building the generator with the host compiler")
add_custom_command(
  OUTPUT ${FFDRIVE_GOLDEN_DIR}/golden.hpp
  COMMAND ${CMAKE_COMMAND} -E make_directory ${FFDRIVE_GOLDEN_DIR}
  COMMAND ${FFDRIVE_GOLDEN_GEN} ${FFDRIVE_SCALAR_VARIANT} ${FFDRIVE_GOLDEN_DIR}/golden.hpp
  DEPENDS ${FFDRIVE_GOLDEN_GEN}
  COMMENT "Golden vectors: recording the ${FFDRIVE_SCALAR_VARIANT} controller on the host"
  VERBATIM)

# The replay image: ISR_SysTick runs the real tick on the recorded encoder counts.
ffdrive_add_image(ffdrive_replay SOURCES replay_main.cpp ${FFDRIVE_GOLDEN_DIR}/golden.hpp)
target_include_directories(ffdrive_replay PRIVATE ${FFDRIVE_GOLDEN_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
if(FFDRIVE_SCALAR_VARIANT STREQUAL "fixed")
  target_compile_definitions(ffdrive_replay PRIVATE FFDRIVE_VARIANT_FIXED)
endif()
# Stack frames per function (.su next to the object); one interrupt, one core: no guard on
# function-local statics (robot::nominal() is built in main before SysTick starts).
target_compile_options(ffdrive_replay PRIVATE -fstack-usage -fno-threadsafe-statics)

# The comparison itself is tested: the same image with one torque perturbed at tick 3000 by the
# smallest amount it must catch (1 LSB in fixed point, 2e-5 relative in float) has to report
# that tick and FAIL.
ffdrive_add_image(ffdrive_replay_selfcheck SOURCES replay_main.cpp ${FFDRIVE_GOLDEN_DIR}/golden.hpp)
target_include_directories(ffdrive_replay_selfcheck PRIVATE ${FFDRIVE_GOLDEN_DIR}
                                                            ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(ffdrive_replay_selfcheck PRIVATE FFDRIVE_REPLAY_INJECT_MISMATCH
                                                            $<$<STREQUAL:${FFDRIVE_SCALAR_VARIANT},fixed>:FFDRIVE_VARIANT_FIXED>)
target_compile_options(ffdrive_replay_selfcheck PRIVATE -fno-threadsafe-statics)
set_tests_properties(${FFDRIVE_TEST_PREFIX}ffdrive_replay_selfcheck.qemu PROPERTIES
                     PASS_REGULAR_EXPRESSION "first mismatching tick: 3000\n.*FAIL")

# ---- The product image -----------------------------------------------------------------------
# ffdrive_fw: the firmware on the board's UART CAN port, the tick in SysTick, client commands,
# the gate path planned at build time (path_gen, host compiler, the host firmware's planner) and
# compiled in. It needs a drive and a client on the other side of the UART: its test is the hil
# scenario `image` of the host tree (tests/hil/), it has no run of its own here.
set(FFDRIVE_PATH_GEN_SRCS ${CMAKE_CURRENT_SOURCE_DIR}/path_gen.cpp
    ${PROJECT_SOURCE_DIR}/host_sim/src/planner.cpp ${PROJECT_SOURCE_DIR}/host_sim/src/teach_points.cpp)
set(FFDRIVE_PATH_GEN ${CMAKE_CURRENT_BINARY_DIR}/path_gen)
set(FFDRIVE_PATH_DIR ${CMAKE_CURRENT_BINARY_DIR}/gate_path)
ffdrive_host_tool(${FFDRIVE_PATH_GEN} SOURCES ${FFDRIVE_PATH_GEN_SRCS}
                  FLAGS "-DFFDRIVE_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}\""
                  DEPENDS ${PROJECT_SOURCE_DIR}/host_sim/include/ffdrive/sim/planner.hpp
                          ${PROJECT_SOURCE_DIR}/host_sim/include/ffdrive/sim/teach_points.hpp
                  COMMENT "Gate path: building the planner with the host compiler")
add_custom_command(
  OUTPUT ${FFDRIVE_PATH_DIR}/gate_path.hpp
  COMMAND ${CMAKE_COMMAND} -E make_directory ${FFDRIVE_PATH_DIR}
  COMMAND ${FFDRIVE_PATH_GEN} ${FFDRIVE_PATH_DIR}/gate_path.hpp
  DEPENDS ${FFDRIVE_PATH_GEN} ${PROJECT_SOURCE_DIR}/host_sim/data/gate_points.csv
  COMMENT "Gate path: planning it for the product image"
  VERBATIM)
# ffdrive_add_fw_image(<name> [NO_RUN] [DEFINES ...]): the product image's sources with its gate
# path, lockstep on this board, the variant's scalar.
function(ffdrive_add_fw_image name)
  cmake_parse_arguments(FW "NO_RUN" "" "DEFINES" ${ARGN})
  set(run "")
  if(FW_NO_RUN)
    set(run NO_RUN)
  endif()
  ffdrive_add_image(${name} SOURCES fw_main.cpp ${FFDRIVE_PATH_DIR}/gate_path.hpp ${run})
  target_include_directories(${name} PRIVATE ${FFDRIVE_PATH_DIR})
  target_link_libraries(${name} PRIVATE ffdrive_node_core)
  target_compile_definitions(${name} PRIVATE FFDRIVE_FW_LOCKSTEP ${FW_DEFINES}
                             $<$<STREQUAL:${FFDRIVE_SCALAR_VARIANT},fixed>:FFDRIVE_VARIANT_FIXED>)
  # Stack frames per function (.su beside the object) for the stack figures in docs/target.md.
  target_compile_options(${name} PRIVATE -fstack-usage -fno-threadsafe-statics)
endfunction()
ffdrive_add_fw_image(ffdrive_fw NO_RUN)

# The boot check is tested: the same image with one bit of its parameter file flipped must
# refuse to boot (no controller, nothing on the bus) and say why.
ffdrive_add_fw_image(ffdrive_fw_badparams DEFINES FFDRIVE_FW_CORRUPT_PARAMS)
set_tests_properties(${FFDRIVE_TEST_PREFIX}ffdrive_fw_badparams.qemu PROPERTIES
                     PASS_REGULAR_EXPRESSION "compiled parameters: parameter file corrupt[^\n]*\nDH structure: ok\nboot refused: no controller, no torque\nFAIL")
