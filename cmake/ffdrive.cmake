# Project-wide helpers.

# Strict warnings on project code (not on Eigen/Simbody, which are SYSTEM includes).
function(ffdrive_strict_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Werror -Wshadow -Wdouble-promotion
                                           -Wconversion -Wno-sign-conversion)
endfunction()

# Interrupt-safe code generation for the core: no exceptions, no RTTI.
function(ffdrive_core_flags target)
  target_compile_options(${target} PRIVATE $<$<COMPILE_LANGUAGE:CXX>:-fno-exceptions -fno-rtti>)
endfunction()
