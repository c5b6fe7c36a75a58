cmake_minimum_required(VERSION 3.25)
project(ffdrive VERSION 0.1.0 LANGUAGES C CXX ASM)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(FFDRIVE_SANITIZE "Build host code with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
set(FFDRIVE_TEST_PREFIX "" CACHE STRING "Prefix of CTest names in this build tree (keeps names unique across trees)")

include(cmake/ffdrive.cmake)

# A compiler cache when there is one: `make test` builds the host tree a second time in a clean
# clone (sim.demo_from_clone). Paths under the source tree are hashed relative to it, so the
# clone's compiles hit the cache the first tree filled; a -D or a flag that differs still misses.
find_program(FFDRIVE_CCACHE ccache)
if(FFDRIVE_CCACHE AND NOT DEFINED CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_C_COMPILER_LAUNCHER env CCACHE_BASEDIR=${PROJECT_SOURCE_DIR} CCACHE_NOHASHDIR=1 ${FFDRIVE_CCACHE})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_C_COMPILER_LAUNCHER})
endif()

# Eigen is header-only and the one dependency of the core, on host and target alike.
find_path(FFDRIVE_EIGEN_DIR Eigen/Core PATHS /usr/include/eigen3 NO_CMAKE_FIND_ROOT_PATH REQUIRED)
add_library(ffdrive_eigen INTERFACE)
target_include_directories(ffdrive_eigen SYSTEM INTERFACE ${FFDRIVE_EIGEN_DIR})

add_subdirectory(firmware)

if(CMAKE_CROSSCOMPILING)
  enable_testing()
  add_subdirectory(firmware/target)
else()
  if(FFDRIVE_SANITIZE)
    add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
    add_link_options(-fsanitize=address,undefined)
    target_compile_options(ffdrive_core PRIVATE -fsanitize=address,undefined -fno-sanitize-recover=all)
  endif()
  add_subdirectory(hal)
  add_subdirectory(host_sim)
  enable_testing()
  add_subdirectory(tests)
endif()
