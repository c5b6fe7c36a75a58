# Test tiers as CTest labels: unit, sim, hil, target, fuzz, bench.
# Every tests/<label>/*_test.cpp becomes one GoogleTest executable with that label.
find_package(GTest REQUIRED)
include(GoogleTest)

# ffdrive_add_gtest(<file> <label> <libs...>)
function(ffdrive_add_gtest file label)
  get_filename_component(name ${file} NAME_WE)
  ffdrive_simbody_sources_cxx17(${file})
  add_executable(${name} ${file})
  target_link_libraries(${name} PRIVATE ${ARGN} GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  # Tests may include Simbody (through ffdrive_sim_lib): keep its ABI (see host_sim/).
  target_compile_options(${name} PRIVATE -UNDEBUG)
  ffdrive_strict_warnings(${name})
  # One CTest entry per executable keeps the count readable and the runs parallel.
  add_test(NAME ${FFDRIVE_TEST_PREFIX}${label}.${name} COMMAND ${name})
  set_tests_properties(${FFDRIVE_TEST_PREFIX}${label}.${name} PROPERTIES LABELS ${label}
                       TIMEOUT 900)
endfunction()

# The unit tests of the controller and the dynamics that need of the simulator only header-only
# plants and Simbody's rigid chain link ffdrive_sim_rigid, not ffdrive_sim_lib: a change to a
# core header then rebuilds them without the simulator library (scripts/mutate.py runs them
# once per mutation).
set(FFDRIVE_CORE_UNIT_TESTS control_safety_test control_controller_test control_model_error_test
                            robot_rnea_test)
file(GLOB UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/unit/*_test.cpp)
foreach(t ${UNIT_TESTS})
  get_filename_component(_name ${t} NAME_WE)
  if(_name IN_LIST FFDRIVE_CORE_UNIT_TESTS)
    ffdrive_add_gtest(${t} unit ffdrive_core ffdrive_hal_host ffdrive_sim_rigid)
  else()
    ffdrive_add_gtest(${t} unit ffdrive_core ffdrive_hal_host ffdrive_sim_lib)
  endif()
endforeach()

# The teach-point fixtures are found in the source tree.
target_compile_definitions(traj_plan_test PRIVATE FFDRIVE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The command-line layer (host_sim/, with the build's commit) only where it is tested.
target_link_libraries(cli_test PRIVATE ffdrive_cli)

file(GLOB SIM_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/sim/*_test.cpp)
foreach(t ${SIM_TESTS})
  ffdrive_add_gtest(${t} sim ffdrive_core ffdrive_hal_host ffdrive_sim_lib)
endforeach()

# The mutation list of scripts/mutate.py against the tree: every original text found exactly
# once (the run itself, docs/reliability.md "Mutation run", is not a CTest: it rebuilds per
# mutation).
find_package(Python3 COMPONENTS Interpreter)
if(Python3_FOUND)
  add_test(NAME ${FFDRIVE_TEST_PREFIX}unit.mutation_list
           COMMAND ${Python3_EXECUTABLE} ${PROJECT_SOURCE_DIR}/scripts/mutate.py --check)
  set_tests_properties(${FFDRIVE_TEST_PREFIX}unit.mutation_list PROPERTIES LABELS unit)
endif()

# The core must stay hardware-free: no HAL header anywhere under firmware/ (outside target/) but
# the HAL's interfaces (hal.hpp) in the CAN node, firmware/include/ffdrive/node/.
add_test(NAME ${FFDRIVE_TEST_PREFIX}unit.core_has_no_hal_include
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-core-isolation.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(${FFDRIVE_TEST_PREFIX}unit.core_has_no_hal_include PROPERTIES LABELS unit)

# The core library must neither call the heap nor throw (host objects, before any linking).
add_test(NAME ${FFDRIVE_TEST_PREFIX}unit.core_has_no_heap
         COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-no-heap.sh ${CMAKE_NM}
                 $<TARGET_FILE:ffdrive_core>)
set_tests_properties(${FFDRIVE_TEST_PREFIX}unit.core_has_no_heap PROPERTIES LABELS unit)

# Formatting is part of the build contract (.clang-format at the top).
if(NOT FFDRIVE_SANITIZE)
  add_test(NAME unit.clang_format COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-format.sh
                                          ${PROJECT_SOURCE_DIR})
  set_tests_properties(unit.clang_format PROPERTIES LABELS unit)
endif()

# The README's first command from a clean clone of HEAD (tests/sim/demo_from_clone.sh): it
# configures and builds the demo's programs in the clone, so it takes minutes; one per run.
if(NOT FFDRIVE_SANITIZE)
  add_test(NAME sim.demo_from_clone
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/sim/demo_from_clone.sh ${PROJECT_SOURCE_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/demo_from_clone)
  set_tests_properties(sim.demo_from_clone PROPERTIES LABELS sim TIMEOUT 1800
                                                      SKIP_RETURN_CODE 77)
endif()

# The host programs' command lines, as a user and the scripts call them (labels unit and sim).
add_subdirectory(cli)

# Tiers with their own build rules (programs over vcan, fuzzers, benchmarks, QEMU replays) keep
# them in their folder's CMakeLists.txt.
foreach(tier hil fuzz bench target)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${tier}/CMakeLists.txt)
    add_subdirectory(${tier})
  endif()
endforeach()
