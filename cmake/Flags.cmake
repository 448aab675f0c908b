# Compiler flags, all in one place (STYLE.md: "compiler-specific flags in one CMake file").
#
# -ffp-contract=off: g++ contracts a*b+c into FMA depending on vectorisation,
# which would make the threaded and serial paths differ in the last bit; the
# equivalence tests compare them bitwise where the summation order is fixed.
# Never -ffast-math: the kernels rely on IEEE semantics (NaN checks, exact 0).
add_library(spheroshear_flags INTERFACE)
target_compile_options(spheroshear_flags INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -ffp-contract=off>)
if(SPHEROSHEAR_NATIVE)
  target_compile_options(spheroshear_flags INTERFACE $<$<CXX_COMPILER_ID:GNU,Clang>:-march=native>)
endif()
