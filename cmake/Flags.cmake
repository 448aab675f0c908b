# Compiler flags, all in one place (STYLE.md: "compiler-specific flags in one CMake file").
#
# -ffp-contract=off: g++ contracts a*b+c into FMA depending on vectorisation,
# which would make the threaded and serial paths differ in the last bit; the
# equivalence tests compare them bitwise where the summation order is fixed.
# Never -ffast-math: the kernels rely on IEEE semantics (NaN checks, exact 0).
# -fno-math-errno -fno-trapping-math change no result (sqrt and division stay
# correctly rounded; nothing reads errno after math calls or the FP exception
# flags): they let g++ vectorise sqrt and if-convert the selects of the pair
# kernel (kernels/forces.hpp), whose unselected lanes may divide by zero.
add_library(spheroshear_flags INTERFACE)
target_compile_options(spheroshear_flags INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -ffp-contract=off -fno-math-errno -fno-trapping-math>)
if(SPHEROSHEAR_NATIVE)
  target_compile_options(spheroshear_flags INTERFACE $<$<CXX_COMPILER_ID:GNU,Clang>:-march=native>)
endif()
