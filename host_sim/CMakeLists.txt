# Host-only code: the Simbody plant, host-side tools (planning checks, identification, file I/O)
# and the programs that run the firmware core against the plant.
#   host_sim/src/*.cpp          -> static library ffdrive_sim_lib (Simbody, file I/O allowed)
#   host_sim/apps/<name>.cpp    -> executable <name> (ffdrive-sim, ffdrive-plant, ...)
find_package(Simbody REQUIRED)

# CLI11 (header-only) parses the programs' command lines (ffdrive/sim/cli.hpp). Host only:
# nothing under firmware/ includes it.
find_path(FFDRIVE_CLI11_DIR CLI/CLI.hpp)
if(NOT FFDRIVE_CLI11_DIR)
  message(FATAL_ERROR "CLI11 not found (no CLI/CLI.hpp on the include path): install the Debian "
                      "package libcli11-dev (scripts/install-deps.sh does)")
endif()

# The commit of the build (--version, report.md): written at every build by cmake/commit.cmake,
# rewritten only when it changed, into a library of its own so only that file recompiles.
set(FFDRIVE_COMMIT_CPP ${CMAKE_CURRENT_BINARY_DIR}/generated/build_commit.cpp)
set(_commit_cmd ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUT=${FFDRIVE_COMMIT_CPP}
                -P ${PROJECT_SOURCE_DIR}/cmake/commit.cmake)
execute_process(COMMAND ${_commit_cmd})
add_custom_target(ffdrive_commit_stamp COMMAND ${_commit_cmd} BYPRODUCTS ${FFDRIVE_COMMIT_CPP}
                  VERBATIM)

file(GLOB FFDRIVE_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
# The shipped teach points are found in the source tree (default_gate_points_file); one file gets
# the path, so a clone's other objects still match a compiler cache's entries.
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/teach_points.cpp PROPERTIES
                            COMPILE_DEFINITIONS "FFDRIVE_SOURCE_DIR=\"${PROJECT_SOURCE_DIR}\"")
# The command-line layer goes into a library of its own with the commit: a new commit (or the
# first edit after one, "-dirty") relinks the programs and their test, not every test.
list(FILTER FFDRIVE_SIM_SOURCES EXCLUDE REGEX "/src/cli\\.cpp$")
# The Simbody rigid chain (sim::RigidModel, the independent reference for the firmware's RNEA)
# in a library of its own that includes no controller or dynamics header of the core: the unit
# tests that need nothing else of the simulator (tests/CMakeLists.txt) link it instead of
# ffdrive_sim_lib, so a change to a core header rebuilds them alone (scripts/mutate.py rebuilds
# them once per mutation).
set(FFDRIVE_SIM_RIGID_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/src/rigid_model.cpp
                              ${CMAKE_CURRENT_SOURCE_DIR}/src/simbody_chain.cpp)
list(REMOVE_ITEM FFDRIVE_SIM_SOURCES ${FFDRIVE_SIM_RIGID_SOURCES})
ffdrive_simbody_sources_cxx17(${FFDRIVE_SIM_RIGID_SOURCES})
add_library(ffdrive_sim_rigid STATIC ${FFDRIVE_SIM_RIGID_SOURCES})
target_compile_options(ffdrive_sim_rigid PRIVATE -UNDEBUG)
ffdrive_strict_warnings(ffdrive_sim_rigid)
target_include_directories(ffdrive_sim_rigid PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_include_directories(ffdrive_sim_rigid SYSTEM PUBLIC ${Simbody_INCLUDE_DIR})
target_link_libraries(ffdrive_sim_rigid PUBLIC ffdrive_core ffdrive_hal_host ${Simbody_LIBRARIES})

ffdrive_simbody_sources_cxx17(${FFDRIVE_SIM_SOURCES})
if(FFDRIVE_SIM_SOURCES)
  add_library(ffdrive_sim_lib STATIC ${FFDRIVE_SIM_SOURCES})
else()
  add_library(ffdrive_sim_lib INTERFACE)
endif()
get_target_property(_sim_type ffdrive_sim_lib TYPE)
if(_sim_type STREQUAL "INTERFACE_LIBRARY")
  set(_scope INTERFACE)
else()
  set(_scope PUBLIC)
  # Debian's Simbody is built without NDEBUG and its class layouts depend on it.
  target_compile_options(ffdrive_sim_lib PRIVATE -UNDEBUG)
  ffdrive_strict_warnings(ffdrive_sim_lib)
endif()
target_include_directories(ffdrive_sim_lib ${_scope} ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ffdrive_sim_lib ${_scope} ffdrive_core ffdrive_node_core ffdrive_hal_host
                      ffdrive_sim_rigid ${Simbody_LIBRARIES})

add_library(ffdrive_cli STATIC ${CMAKE_CURRENT_SOURCE_DIR}/src/cli.cpp ${FFDRIVE_COMMIT_CPP})
add_dependencies(ffdrive_cli ffdrive_commit_stamp)
target_link_libraries(ffdrive_cli PUBLIC ffdrive_sim_lib)
target_include_directories(ffdrive_cli SYSTEM PUBLIC ${FFDRIVE_CLI11_DIR})
ffdrive_strict_warnings(ffdrive_cli)
target_include_directories(ffdrive_sim_lib SYSTEM ${_scope} ${Simbody_INCLUDE_DIR})

file(GLOB FFDRIVE_APPS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/apps/*.cpp)
foreach(app ${FFDRIVE_APPS})
  get_filename_component(name ${app} NAME_WE)
  ffdrive_simbody_sources_cxx17(${app})
  add_executable(${name} ${app})
  target_link_libraries(${name} PRIVATE ffdrive_cli)
  target_compile_options(${name} PRIVATE -UNDEBUG)
  ffdrive_strict_warnings(${name})
endforeach()
