# The controller core: pure C++ on Eigen alone. No HAL include, no heap, no exceptions, no RTTI.
# Tests, the simulator and the target images all link this one library.
file(GLOB FFDRIVE_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(ffdrive_core STATIC ${FFDRIVE_CORE_SOURCES})
target_include_directories(ffdrive_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ffdrive_core PUBLIC ffdrive_eigen)
# Fixed-size Eigen types only; no vectorised alignment surprises between host and target.
target_compile_definitions(ffdrive_core PUBLIC EIGEN_MAX_STATIC_ALIGN_BYTES=0
                                               EIGEN_DONT_VECTORIZE)
ffdrive_strict_warnings(ffdrive_core)
ffdrive_core_flags(ffdrive_core)
if(NOT CMAKE_CROSSCOMPILING)
  # Lets tests forbid allocation around a call: Eigen::internal::set_is_malloc_allowed(false).
  target_compile_definitions(ffdrive_core PUBLIC EIGEN_RUNTIME_NO_MALLOC)
endif()

# The CAN node (include/ffdrive/node/, header-only): the core plus the HAL's interfaces
# (hal/include/ffdrive/hal/hal.hpp: CanPort, EventSink), nothing else of the HAL.
add_library(ffdrive_node_core INTERFACE)
target_include_directories(ffdrive_node_core INTERFACE ${PROJECT_SOURCE_DIR}/hal/include)
target_link_libraries(ffdrive_node_core INTERFACE ffdrive_core)
