# Firmware images for the drive MCU, run under QEMU's MPS2 boards.
find_program(FFDRIVE_QEMU qemu-system-arm REQUIRED)

add_library(ffdrive_board OBJECT mps2/startup.cpp)
target_include_directories(ffdrive_board PUBLIC ${PROJECT_SOURCE_DIR}/hal/target/mps2)
target_link_libraries(ffdrive_board PUBLIC ffdrive_core)
ffdrive_strict_warnings(ffdrive_board)
ffdrive_core_flags(ffdrive_board)

set(FFDRIVE_LINKER_SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/mps2/mps2.ld)

# ffdrive_add_image(<name> SOURCES ... [ARGS ...]): an ELF image, its size printed after the
# build, a `target` test that runs it under QEMU and a `target` test that its link has no heap.
function(ffdrive_add_image name)
  cmake_parse_arguments(IMG "" "" "SOURCES" ${ARGN})
  add_executable(${name} ${IMG_SOURCES} $<TARGET_OBJECTS:ffdrive_board>)
  set_target_properties(${name} PROPERTIES SUFFIX ".elf")
  target_link_libraries(${name} PRIVATE ffdrive_board ffdrive_core)
  target_link_options(${name} PRIVATE -T${FFDRIVE_LINKER_SCRIPT} -Wl,-Map=${name}.map)
  set_target_properties(${name} PROPERTIES LINK_DEPENDS ${FFDRIVE_LINKER_SCRIPT})
  ffdrive_strict_warnings(${name})
  ffdrive_core_flags(${name})
  add_custom_command(TARGET ${name} POST_BUILD COMMAND ${CMAKE_SIZE} $<TARGET_FILE:${name}>
                     VERBATIM)
  add_test(NAME ${FFDRIVE_TEST_PREFIX}${name}.qemu
           COMMAND ${PROJECT_SOURCE_DIR}/scripts/run-qemu.sh ${FFDRIVE_QEMU_MACHINE}
                   $<TARGET_FILE:${name}>)
  set_tests_properties(${FFDRIVE_TEST_PREFIX}${name}.qemu PROPERTIES LABELS target TIMEOUT 300)
  add_test(NAME ${FFDRIVE_TEST_PREFIX}${name}.no_heap
           COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-no-heap.sh ${CMAKE_NM}
                   $<TARGET_FILE:${name}>)
  set_tests_properties(${FFDRIVE_TEST_PREFIX}${name}.no_heap PROPERTIES LABELS target)
endfunction()

ffdrive_add_image(ffdrive_boot SOURCES boot_main.cpp)
