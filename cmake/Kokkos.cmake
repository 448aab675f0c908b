# Kokkos for the optional Kokkos launcher (kernels/launch_kokkos.hpp).
#
# A Kokkos installation's CMake package is used when it is usable. Debian's
# libtrilinos-kokkos-dev (Kokkos 3.4 from Trilinos 13.2, Serial backend) ships
# a KokkosConfig.cmake whose imported target names a non-existent include
# directory (/usr/lib/include), so there the header and library are found
# directly instead.
find_package(Kokkos CONFIG QUIET)
set(_kokkos_ok FALSE)
if(TARGET Kokkos::kokkos)
  get_target_property(_kokkos_inc Kokkos::kokkos INTERFACE_INCLUDE_DIRECTORIES)
  set(_kokkos_ok TRUE)
  foreach(dir ${_kokkos_inc})
    if(NOT dir MATCHES "^\\$<" AND NOT EXISTS "${dir}")
      set(_kokkos_ok FALSE)
    endif()
  endforeach()
endif()
add_library(spheroshear_kokkos INTERFACE)
target_compile_definitions(spheroshear_kokkos INTERFACE SPHEROSHEAR_KOKKOS)
if(_kokkos_ok)
  target_link_libraries(spheroshear_kokkos INTERFACE Kokkos::kokkos)
  message(STATUS "Kokkos: CMake package ${Kokkos_DIR}")
else()
  find_path(SPHEROSHEAR_KOKKOS_INCLUDE Kokkos_Core.hpp PATH_SUFFIXES trilinos)
  find_library(SPHEROSHEAR_KOKKOS_CORE NAMES kokkoscore trilinos_kokkoscore)
  if(NOT SPHEROSHEAR_KOKKOS_INCLUDE OR NOT SPHEROSHEAR_KOKKOS_CORE)
    message(FATAL_ERROR "SPHEROSHEAR_ENABLE_KOKKOS=ON but Kokkos was not found: install "
                        "libtrilinos-kokkos-dev (Debian) or set Kokkos_DIR")
  endif()
  target_include_directories(spheroshear_kokkos SYSTEM INTERFACE ${SPHEROSHEAR_KOKKOS_INCLUDE})
  target_link_libraries(spheroshear_kokkos INTERFACE ${SPHEROSHEAR_KOKKOS_CORE} ${CMAKE_DL_LIBS})
  message(STATUS "Kokkos: ${SPHEROSHEAR_KOKKOS_CORE} (headers in ${SPHEROSHEAR_KOKKOS_INCLUDE})")
endif()
