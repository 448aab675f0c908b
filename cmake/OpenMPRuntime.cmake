# The OpenMP runtime of the host threads (kernels/launch.hpp), chosen here.
#
# g++ builds link LLVM's libomp (Debian: libomp-14-dev, installed by
# scripts/setup-deps) through its libgomp-compatible entry points, in place
# of g++'s own libgomp. libgomp makes futex system calls at forks, joins and
# barriers, even while the other threads spin, and in a VM a system call is
# costly against a time step at N ~ 10^3; libomp makes none. bench_runtime
# against bench_runtime_gomp compares the two (docs/performance.md, "LLVM
# libomp instead of libgomp").
#
# SPHEROSHEAR_OPENMP_RUNTIME: auto (libomp when found, else libgomp), llvm
# (libomp or fail), gnu (libgomp). The offload build keeps libgomp (the nvptx
# plugin is libgomp's) and so does the Kokkos build (its library may bring
# libgomp along, and a process must have one OpenMP runtime). Clang builds use
# libomp anyway (OpenMP::OpenMP_CXX).
set(SPHEROSHEAR_OPENMP_RUNTIME auto CACHE STRING "OpenMP runtime of a g++ host build: auto, llvm or gnu")
set_property(CACHE SPHEROSHEAR_OPENMP_RUNTIME PROPERTY STRINGS auto llvm gnu)
if(NOT SPHEROSHEAR_OPENMP_RUNTIME MATCHES "^(auto|llvm|gnu)$")
  message(FATAL_ERROR "SPHEROSHEAR_OPENMP_RUNTIME=${SPHEROSHEAR_OPENMP_RUNTIME}: expected auto, llvm or gnu")
endif()
add_library(spheroshear_openmp INTERFACE)
# Stale libomp registrations of killed processes, removed at start-up.
target_sources(spheroshear_openmp INTERFACE ${CMAKE_SOURCE_DIR}/host/base/openmp_registration.cpp)
set(_sph_libomp OFF)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND NOT SPHEROSHEAR_ENABLE_OFFLOAD
   AND NOT SPHEROSHEAR_ENABLE_KOKKOS AND NOT SPHEROSHEAR_OPENMP_RUNTIME STREQUAL "gnu")
  find_library(SPHEROSHEAR_LIBOMP NAMES omp
    PATHS /usr/lib/llvm-14/lib /usr/lib/llvm-15/lib /usr/lib/llvm-16/lib /usr/lib/llvm-17/lib)
  if(SPHEROSHEAR_LIBOMP)
    set(_sph_libomp ON)
  elseif(SPHEROSHEAR_OPENMP_RUNTIME STREQUAL "llvm")
    message(FATAL_ERROR "SPHEROSHEAR_OPENMP_RUNTIME=llvm: libomp not found (apt-get install libomp-14-dev)")
  endif()
endif()
if(_sph_libomp)
  find_package(Threads REQUIRED)
  # Compile with g++'s -fopenmp, link libomp instead of -fopenmp's libgomp.
  target_compile_options(spheroshear_openmp INTERFACE -fopenmp)
  target_link_libraries(spheroshear_openmp INTERFACE ${SPHEROSHEAR_LIBOMP} Threads::Threads)
  message(STATUS "OpenMP runtime: LLVM libomp (${SPHEROSHEAR_LIBOMP})")
else()
  target_link_libraries(spheroshear_openmp INTERFACE OpenMP::OpenMP_CXX)
  message(STATUS "OpenMP runtime: the compiler's (${OpenMP_CXX_FLAGS})")
endif()
