# Compiler flags, all in one place, so that a compiler-specific flag is never
# scattered across targets.
#
# -ffp-contract=off: g++ contracts a*b+c into FMA depending on vectorisation,
# which would make the threaded and serial paths differ in the last bit; the
# equivalence tests compare them bitwise where the summation order is fixed.
# -Werror=switch: the choices of contact law, precision and integrator are
# switches without a default branch (kernels/laws.hpp, host/scene/scene.hpp,
# host/engine/engine.cpp), so an enumerator without its case fails to compile.
# Never -ffast-math: the kernels rely on IEEE semantics (NaN checks, exact 0).
# -fno-math-errno -fno-trapping-math change no result (sqrt and division stay
# correctly rounded; nothing reads errno after math calls or the FP exception
# flags): they let g++ vectorise sqrt and if-convert the selects of the pair
# kernel (kernels/forces.hpp), whose unselected lanes may divide by zero.
add_library(spheroshear_flags INTERFACE)
target_compile_options(spheroshear_flags INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Werror=switch -ffp-contract=off -fno-math-errno -fno-trapping-math>)
if(SPHEROSHEAR_NATIVE)
  target_compile_options(spheroshear_flags INTERFACE $<$<CXX_COMPILER_ID:GNU,Clang>:-march=native>)
endif()

# Vector gather instructions (vgatherdpd). g++ 12 vectorises the pair kernel's
# reads of x[lo], y[lo], x[hi], y[hi] into them. On this machine's CPU (AMD
# EPYC, AVX-512, which g++ 12 tunes as znver3) they are slower than the scalar
# loads and inserts g++ writes without them, and the results are the same
# bits either way (docs/performance.md, "No vector gather instructions").
# Intel parts with the gather-data-sampling microcode are slow at them too.
# ON restores them.
option(SPHEROSHEAR_VECTOR_GATHERS "Let g++ emit vector gather instructions on x86" OFF)
if(NOT SPHEROSHEAR_VECTOR_GATHERS AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU"
   AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64")
  target_compile_options(spheroshear_flags INTERFACE
    -mtune-ctrl=^use_gather_2parts,^use_gather_4parts,^use_gather)
endif()

# The build's target for run.json and the start-up CPU check
# (host/app/cpu_target.hpp): host/app/build_target.cpp gets the -march that g++
# resolves "native" (or CMAKE_CXX_FLAGS' -march) to; host/app/cpu_target_check.cpp, whose constructor compares the
# build's features with the CPU's before any other code runs, is compiled for
# baseline x86-64 so that it cannot itself use a missing instruction.
set(_sph_resolved "")
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  separate_arguments(_sph_march_flags UNIX_COMMAND "${CMAKE_CXX_FLAGS}")
  if(SPHEROSHEAR_NATIVE)
    list(APPEND _sph_march_flags -march=native)
  endif()
  execute_process(COMMAND ${CMAKE_CXX_COMPILER} ${_sph_march_flags} -Q --help=target
    OUTPUT_VARIABLE _sph_target ERROR_QUIET)
  if(_sph_target MATCHES "\n[ \t]+-march=[ \t]+([^ \t\n]+)")
    set(_sph_resolved "${CMAKE_MATCH_1}")
  endif()
endif()
if(SPHEROSHEAR_NATIVE AND _sph_resolved)
  set(SPHEROSHEAR_BUILD_MARCH "native (${_sph_resolved})")
elseif(SPHEROSHEAR_NATIVE)
  set(SPHEROSHEAR_BUILD_MARCH "native")
elseif(_sph_resolved)
  set(SPHEROSHEAR_BUILD_MARCH "${_sph_resolved}")
else()
  set(SPHEROSHEAR_BUILD_MARCH "the compiler's default")
endif()
set_source_files_properties(${CMAKE_SOURCE_DIR}/host/app/build_target.cpp PROPERTIES
  COMPILE_DEFINITIONS "SPHEROSHEAR_BUILD_MARCH=\"${SPHEROSHEAR_BUILD_MARCH}\"")
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang" AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64|amd64")
  set_source_files_properties(${CMAKE_SOURCE_DIR}/host/app/cpu_target_check.cpp PROPERTIES
    COMPILE_OPTIONS "-march=x86-64;-mtune=generic")
endif()
