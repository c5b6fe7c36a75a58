# fuzz: libFuzzer harnesses for the frame codec, the command parser, the firmware session's frame
# handling, the parameter-file loader and the UART framing's decoder (docs/reliability.md). libFuzzer needs clang
# (-fsanitize=fuzzer) while the host presets build with g++, so each harness is compiled by a
# custom command that calls clang++ directly; the harnesses include header-only code only (codec,
# controller, session, parameter file), so nothing built by g++ is linked in.
#
# One tree is enough: the sanitizer tree skips them (the harnesses carry ASan + UBSan already).
# A machine without a working clang++ -fsanitize=fuzzer skips them with a message.
if(FFDRIVE_SANITIZE OR CMAKE_CROSSCOMPILING)
  return()
endif()

# The committed seed corpus is written by this generator (g++, strict warnings, so it keeps
# compiling with the protocol): fuzz_seed_gen tests/fuzz/corpus
add_executable(fuzz_seed_gen seed_gen.cpp)
target_link_libraries(fuzz_seed_gen PRIVATE ffdrive_core ffdrive_node_core)
ffdrive_strict_warnings(fuzz_seed_gen)

set(FFDRIVE_FUZZ_SECONDS 60 CACHE STRING "Seconds each fuzz test runs its harness")

find_program(FFDRIVE_CLANGXX NAMES clang++ clang++-14 clang++-15 clang++-16)
if(NOT FFDRIVE_CLANGXX)
  message(STATUS "fuzz: no clang++ found; fuzz tests not built")
  return()
endif()

# Does clang++ link a libFuzzer program with both sanitizers? (libclang-rt-*-dev)
if(NOT DEFINED FFDRIVE_FUZZ_WORKS)
  set(_probe ${CMAKE_CURRENT_BINARY_DIR}/probe)
  file(MAKE_DIRECTORY ${_probe})
  file(WRITE ${_probe}/probe.cpp
       "#include <cstddef>\n#include <cstdint>\n"
       "extern \"C\" int LLVMFuzzerTestOneInput(const std::uint8_t*, std::size_t) { return 0; }\n")
  execute_process(COMMAND ${FFDRIVE_CLANGXX} -std=c++20 -fsanitize=fuzzer,address,undefined
                          ${_probe}/probe.cpp -o ${_probe}/probe
                  RESULT_VARIABLE _rc OUTPUT_QUIET ERROR_QUIET)
  if(_rc EQUAL 0)
    set(FFDRIVE_FUZZ_WORKS ON CACHE INTERNAL "clang++ builds libFuzzer programs")
  else()
    set(FFDRIVE_FUZZ_WORKS OFF CACHE INTERNAL "clang++ builds libFuzzer programs")
  endif()
endif()
if(NOT FFDRIVE_FUZZ_WORKS)
  message(STATUS "fuzz: ${FFDRIVE_CLANGXX} cannot link -fsanitize=fuzzer,address,undefined; "
                 "fuzz tests not built")
  return()
endif()

set(_fuzz_flags
    -std=c++20 -O2 -g -fno-omit-frame-pointer -fsanitize=fuzzer,address,undefined
    -fno-sanitize-recover=all -Wall -Wextra -DEIGEN_MAX_STATIC_ALIGN_BYTES=0 -DEIGEN_DONT_VECTORIZE
    -I${PROJECT_SOURCE_DIR}/firmware/include -I${PROJECT_SOURCE_DIR}/hal/include
    -I${PROJECT_SOURCE_DIR}/host_sim/include -I${CMAKE_CURRENT_SOURCE_DIR}
    -isystem ${FFDRIVE_EIGEN_DIR})

# harness name -> source; the seeds live in corpus/<name>/.
foreach(name codec command session param_file serial_frame)
  set(src ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_${name}.cpp)
  set(bin ${CMAKE_CURRENT_BINARY_DIR}/fuzz_${name})
  add_custom_command(
    OUTPUT ${bin}
    COMMAND ${FFDRIVE_CLANGXX} ${_fuzz_flags} -MD -MF ${bin}.d ${src} -o ${bin}
    DEPENDS ${src}
    DEPFILE ${bin}.d
    COMMENT "clang++ libFuzzer harness fuzz_${name}"
    VERBATIM)
  add_custom_target(fuzz_${name}_harness ALL DEPENDS ${bin})
  set(test ${FFDRIVE_TEST_PREFIX}fuzz.${name})
  add_test(NAME ${test}
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzz.sh ${name} ${bin}
                   ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name} ${CMAKE_CURRENT_BINARY_DIR}/${name}
                   ${FFDRIVE_FUZZ_SECONDS})
  set_tests_properties(${test} PROPERTIES LABELS fuzz TIMEOUT 400)
endforeach()
