# The HAL: interfaces in include/ffdrive/hal, host implementations in host/.
# (The target side lives in target/ and is built by firmware/target.)
file(GLOB FFDRIVE_HAL_HOST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/host/*.cpp)
if(FFDRIVE_HAL_HOST_SOURCES)
  add_library(ffdrive_hal_host STATIC ${FFDRIVE_HAL_HOST_SOURCES})
else()
  add_library(ffdrive_hal_host INTERFACE)
endif()
target_include_directories(ffdrive_hal_host ${FFDRIVE_HAL_SCOPE} INTERFACE
                           ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(ffdrive_hal_host INTERFACE ffdrive_core)
