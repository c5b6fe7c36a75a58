# Benchmarks (CTest label `bench`, excluded from `make test`): the tick and its stages against
# the libraries a user would otherwise pick (KDL's ChainIdSolver_RNE, Simbody's inverse
# dynamics), all built from the one robot description. `make bench` runs the full benchmark
# (scripts/bench.sh); the CTest entry is a short run that also checks the torques agree.
find_package(benchmark REQUIRED)
find_package(orocos_kdl REQUIRED)
find_package(Simbody REQUIRED)

# The Simbody baseline compiles as C++17 without NDEBUG (cmake/ffdrive.cmake); its header
# holds no Simbody type, so the other sources stay C++20 with NDEBUG.
set(FFDRIVE_BENCH_SIMBODY ${CMAKE_CURRENT_SOURCE_DIR}/simbody_baseline.cpp)
ffdrive_simbody_sources_cxx17(${FFDRIVE_BENCH_SIMBODY})

add_executable(ffdrive_bench ${CMAKE_CURRENT_SOURCE_DIR}/bench_main.cpp
                             ${CMAKE_CURRENT_SOURCE_DIR}/kdl_baseline.cpp ${FFDRIVE_BENCH_SIMBODY})
target_link_libraries(ffdrive_bench PRIVATE ffdrive_core ffdrive_sim_lib benchmark::benchmark ${orocos_kdl_LIBRARIES}
                                            ${Simbody_LIBRARIES})
target_include_directories(ffdrive_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_include_directories(ffdrive_bench SYSTEM PRIVATE ${orocos_kdl_INCLUDE_DIRS}
                                                        ${Simbody_INCLUDE_DIR})
ffdrive_strict_warnings(ffdrive_bench)
# KDL's headers are not clean under -Wshadow/-Wconversion; keep the strict set on our own code
# by treating them as system headers above.

add_test(NAME ${FFDRIVE_TEST_PREFIX}bench.ffdrive_bench
         COMMAND ffdrive_bench --benchmark_min_time=0.01)
set_tests_properties(${FFDRIVE_TEST_PREFIX}bench.ffdrive_bench PROPERTIES LABELS bench TIMEOUT 300)
