# Host side of the target tier. The cross builds compile their own golden-vector generator with
# the host compiler and run it at build time (firmware/target/CMakeLists.txt); here the same
# generator is built with the project's strict warnings and run for both variants: it plans the
# gate, records the scenario against the rigid plant and fails unless a fresh controller fed
# only the recorded inputs reproduces every recorded output bit for bit.
add_executable(golden_gen golden_gen.cpp)
target_include_directories(golden_gen PRIVATE ${PROJECT_SOURCE_DIR}/firmware/target
                                              ${PROJECT_SOURCE_DIR}/host_sim/include)
target_link_libraries(golden_gen PRIVATE ffdrive_core)
ffdrive_strict_warnings(golden_gen)
# Under ASan+UBSan (Debug) one lap instead of five keeps the run near 15 s.
set(FFDRIVE_GOLDEN_MIN_TICKS 5200)
if(FFDRIVE_SANITIZE)
  set(FFDRIVE_GOLDEN_MIN_TICKS 1000)
endif()
foreach(variant fixed float)
  add_test(NAME ${FFDRIVE_TEST_PREFIX}unit.golden_replay_${variant}
           COMMAND golden_gen ${variant} ${CMAKE_CURRENT_BINARY_DIR}/golden_${variant}.hpp
                   ${FFDRIVE_GOLDEN_MIN_TICKS})
  set_tests_properties(${FFDRIVE_TEST_PREFIX}unit.golden_replay_${variant} PROPERTIES LABELS unit
                       PASS_REGULAR_EXPRESSION "reproduces every tick")
endforeach()
