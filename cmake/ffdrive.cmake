# Project-wide helpers.

# Strict warnings on project code (not on Eigen/Simbody, which are SYSTEM includes).
function(ffdrive_strict_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Werror -Wshadow -Wdouble-promotion
                                           -Wconversion -Wno-sign-conversion)
  # GCC 12 reports bogus -Wrestrict on std::string concatenation at -O3 (GCC bug 105651).
  target_compile_options(${target} PRIVATE -Wno-restrict)
endfunction()

# Interrupt-safe code generation for the core: no exceptions, no RTTI.
function(ffdrive_core_flags target)
  target_compile_options(${target} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-fno-exceptions -fno-rtti>)
endfunction()

# Simbody 3.7's headers do not compile as C++20 (ambiguous rewritten operator== on its index
# types), so every translation unit that includes them is compiled as C++17 (and without
# NDEBUG, see host_sim/). Such a file may include only C++17-clean project headers
# (types.hpp, robot/description.hpp, its own pimpl header): keep C++20 code on the other side
# of the pimpl.
function(ffdrive_simbody_sources_cxx17)
  foreach(src ${ARGN})
    file(STRINGS ${src} _hits REGEX "#[ \t]*include[ \t]*[<\"](Simbody|SimTK|simbody/)")
    if(_hits)
      set_source_files_properties(${src} PROPERTIES COMPILE_OPTIONS "-std=c++17;-UNDEBUG")
    endif()
  endforeach()
endfunction()
