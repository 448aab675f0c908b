# OpenMP target offload (kernels/launch_offload.hpp, Backend::Offload), every
# compiler-specific offload flag in this one file.
#
# SPHEROSHEAR_OFFLOAD_TARGET picks the device code:
#   host    clang: -fopenmp-targets=x86_64-pc-linux-gnu. Target regions run on
#           a host "device" with its own memory (libomptarget.rtl.x86_64.so),
#           so a missing copy is a wrong answer on a machine without a GPU:
#           what CI tests with (OMP_TARGET_OFFLOAD=MANDATORY).
#   nvptx   g++: -foffload=nvptx-none, PTX for SPHEROSHEAR_OFFLOAD_ARCH
#           (default sm_80: g++ 12's newest -misa; its default sm_35 is
#           rejected by the CUDA 13 assembler), -lm for the device's libm.
#           The driver JIT-compiles the PTX for newer GPUs (sm_90) at first
#           use. clang: -fopenmp-targets=nvptx64-nvidia-cuda with
#           -march=SPHEROSHEAR_OFFLOAD_ARCH; clang 14 knows up to sm_86 and
#           embeds SASS only (no PTX), so its sm_80 code does not run on sm_90.
#
# The flags go on every link line of the build (an interface target that
# spheroshear_kernels carries). With g++ they are on every compile line too;
# clang compiles device code only for SPHEROSHEAR_OFFLOAD_SOURCES, the files
# with target regions (the other files only call them: half the compile
# time of a host-offload build), and links them with plain objects. clang 14's
# driver does not take device code out of static archives (the target
# regions then fail with "Unable to generate entries table"), so with clang
# the host library spheroshear_core is a shared library instead; g++
# handles archives.
set(SPHEROSHEAR_OFFLOAD_SOURCES ${CMAKE_SOURCE_DIR}/host/engine/engine.cpp ${CMAKE_SOURCE_DIR}/host/engine/device_array.cpp)
set(SPHEROSHEAR_OFFLOAD_TARGET "host" CACHE STRING "Offload device code: host (clang) or nvptx (g++ or clang)")
set_property(CACHE SPHEROSHEAR_OFFLOAD_TARGET PROPERTY STRINGS host nvptx)
set(SPHEROSHEAR_OFFLOAD_ARCH "sm_80" CACHE STRING "GPU architecture of the nvptx device code")

add_library(spheroshear_offload INTERFACE)
target_compile_definitions(spheroshear_offload INTERFACE SPHEROSHEAR_OFFLOAD)
set(SPHEROSHEAR_CORE_LIBRARY_TYPE STATIC)

if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  if(SPHEROSHEAR_OFFLOAD_TARGET STREQUAL "host")
    set(_sph_offload -fopenmp=libomp -fopenmp-targets=x86_64-pc-linux-gnu)
  elseif(SPHEROSHEAR_OFFLOAD_TARGET STREQUAL "nvptx")
    set(_sph_offload -fopenmp=libomp -fopenmp-targets=nvptx64-nvidia-cuda
        -Xopenmp-target=nvptx64-nvidia-cuda -march=${SPHEROSHEAR_OFFLOAD_ARCH})
  else()
    message(FATAL_ERROR "SPHEROSHEAR_OFFLOAD_TARGET=${SPHEROSHEAR_OFFLOAD_TARGET}: use host or nvptx")
  endif()
  set(SPHEROSHEAR_CORE_LIBRARY_TYPE SHARED)
  # clang reports every `simd` loop its device code generator leaves scalar
  # (loops with inner loops: the gather, the list build); simd is there for
  # g++'s nvptx lanes (kernels/launch_offload.hpp) and changes no result.
  target_compile_options(spheroshear_offload INTERFACE -Wno-pass-failed)
  # With -march=native (SPHEROSHEAR_NATIVE, cmake/Flags.cmake) clang 14 files
  # the device code of an object as "openmp-x86_64-pc-linux-gnu-native", and
  # a link line without the flag finds none of it (the same entries-table
  # failure at the first target region), so the link gets it too.
  if(SPHEROSHEAR_NATIVE)
    target_link_options(spheroshear_offload INTERFACE -march=native)
  endif()
elseif(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  if(NOT SPHEROSHEAR_OFFLOAD_TARGET STREQUAL "nvptx")
    message(FATAL_ERROR "SPHEROSHEAR_OFFLOAD_TARGET=${SPHEROSHEAR_OFFLOAD_TARGET} with g++: only nvptx "
                        "(host offload needs clang: -DCMAKE_CXX_COMPILER=clang++-14)")
  endif()
  execute_process(COMMAND ${CMAKE_CXX_COMPILER} -v ERROR_VARIABLE _sph_gxx_v OUTPUT_QUIET)
  if(NOT _sph_gxx_v MATCHES "OFFLOAD_TARGET_NAMES=[^\n]*nvptx-none")
    message(FATAL_ERROR "${CMAKE_CXX_COMPILER} has no nvptx offload compiler: install gcc-12-offload-nvptx "
                        "(Debian) or use clang")
  endif()
  set(_sph_offload -fopenmp -foffload=nvptx-none
      "-foffload-options=nvptx-none=-misa=${SPHEROSHEAR_OFFLOAD_ARCH}" -foffload-options=nvptx-none=-lm)
else()
  message(FATAL_ERROR "SPHEROSHEAR_ENABLE_OFFLOAD needs clang or g++, not ${CMAKE_CXX_COMPILER_ID}")
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  set_source_files_properties(${SPHEROSHEAR_OFFLOAD_SOURCES} PROPERTIES COMPILE_OPTIONS "${_sph_offload}")
else()
  target_compile_options(spheroshear_offload INTERFACE ${_sph_offload})
endif()
target_link_options(spheroshear_offload INTERFACE ${_sph_offload})
message(STATUS "offload: ${CMAKE_CXX_COMPILER_ID} ${SPHEROSHEAR_OFFLOAD_TARGET} (${_sph_offload}), "
               "spheroshear_core ${SPHEROSHEAR_CORE_LIBRARY_TYPE}")
