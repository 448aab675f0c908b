cmake_minimum_required(VERSION 3.22)
project(spheroshear VERSION 0.1.0 LANGUAGES CXX)

# Options (see docs/ARCHITECTURE.md, "Build").
option(SPHEROSHEAR_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SPHEROSHEAR_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(SPHEROSHEAR_NATIVE "Compile for the building machine's CPU (-march=native)" ON)
option(SPHEROSHEAR_ENABLE_KOKKOS "Add the Kokkos launcher (Debian: libtrilinos-kokkos-dev)" OFF)
option(SPHEROSHEAR_ENABLE_OFFLOAD "Add the OpenMP target offload launcher (cmake/Offload.cmake)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(cmake/Flags.cmake)
include(cmake/Sanitizers.cmake)

find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(ZLIB REQUIRED)
include(cmake/OpenMPRuntime.cmake)

# Version and commit for run.json.
execute_process(COMMAND git rev-parse --short=12 HEAD
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR} OUTPUT_VARIABLE SPHEROSHEAR_GIT_COMMIT
  OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT SPHEROSHEAR_GIT_COMMIT)
  set(SPHEROSHEAR_GIT_COMMIT "unknown")
endif()

# Device-portable kernels: header-only, no dependencies beyond the launchers.
add_library(spheroshear_kernels INTERFACE)
target_include_directories(spheroshear_kernels INTERFACE ${CMAKE_SOURCE_DIR})
target_link_libraries(spheroshear_kernels INTERFACE spheroshear_openmp spheroshear_flags)
# The host launchers' thread team (kernels/team.hpp) runs std::threads.
find_package(Threads REQUIRED)
target_link_libraries(spheroshear_kernels INTERFACE Threads::Threads)
if(SPHEROSHEAR_ENABLE_KOKKOS)
  include(cmake/Kokkos.cmake)
  target_link_libraries(spheroshear_kernels INTERFACE spheroshear_kokkos)
endif()
set(SPHEROSHEAR_CORE_LIBRARY_TYPE STATIC)
if(SPHEROSHEAR_ENABLE_OFFLOAD)
  include(cmake/Offload.cmake)
  target_link_libraries(spheroshear_kernels INTERFACE spheroshear_offload)
endif()

# Host layer: every folder of host/ (docs/ARCHITECTURE.md, "Layers"), less
# the command line's main. Includes name paths from the source root
# ("host/engine/engine.hpp", "kernels/box.hpp"), through spheroshear_kernels.
file(GLOB_RECURSE SPHEROSHEAR_HOST_SOURCES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/host/*.cpp)
list(FILTER SPHEROSHEAR_HOST_SOURCES EXCLUDE REGEX ".*/host/app/main\\.cpp$")
# The Python extension's sources (host/python/) build the module, not the library.
list(FILTER SPHEROSHEAR_HOST_SOURCES EXCLUDE REGEX ".*/host/python/.*")
# Not a library member, which no program would pull in: an interface source of
# the OpenMP runtime target, compiled into every program (host/base/openmp_registration.cpp).
list(FILTER SPHEROSHEAR_HOST_SOURCES EXCLUDE REGEX ".*/host/base/openmp_registration\\.cpp$")
add_library(spheroshear_core ${SPHEROSHEAR_CORE_LIBRARY_TYPE} ${SPHEROSHEAR_HOST_SOURCES})
target_link_libraries(spheroshear_core PUBLIC spheroshear_kernels
  tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json Eigen3::Eigen ZLIB::ZLIB)
target_compile_definitions(spheroshear_core PRIVATE
  SPHEROSHEAR_VERSION="${PROJECT_VERSION}" SPHEROSHEAR_GIT_COMMIT="${SPHEROSHEAR_GIT_COMMIT}")

# Installed layout (docs/operations.md, "Installing"): bin/spheroshear and
# share/spheroshear/scripts, found relative to the binary at run time; the
# build tree's binary uses the source tree's scripts/.
include(GNUInstallDirs)
set(SPHEROSHEAR_INSTALL_SCRIPTSDIR ${CMAKE_INSTALL_DATADIR}/spheroshear/scripts)
file(RELATIVE_PATH SPHEROSHEAR_INSTALLED_SCRIPTS ${CMAKE_INSTALL_PREFIX}/${CMAKE_INSTALL_BINDIR}
  ${CMAKE_INSTALL_PREFIX}/${SPHEROSHEAR_INSTALL_SCRIPTSDIR})

add_executable(spheroshear host/app/main.cpp)
target_link_libraries(spheroshear PRIVATE spheroshear_core CLI11::CLI11)
target_compile_definitions(spheroshear PRIVATE
  SPHEROSHEAR_VERSION="${PROJECT_VERSION}" SPHEROSHEAR_GIT_COMMIT="${SPHEROSHEAR_GIT_COMMIT}"
  SPHEROSHEAR_SCRIPTS_DIR="${CMAKE_SOURCE_DIR}/scripts" SPHEROSHEAR_BUILD_DIR="${CMAKE_CURRENT_BINARY_DIR}"
  SPHEROSHEAR_INSTALLED_SCRIPTS="${SPHEROSHEAR_INSTALLED_SCRIPTS}")
# libomp lives outside the linker's default path (/usr/lib/llvm-14/lib): the
# installed binary keeps that directory in its RPATH.
set_target_properties(spheroshear PROPERTIES INSTALL_RPATH_USE_LINK_PATH ON)
install(TARGETS spheroshear RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# What the subcommands run: plot, render (and snapshot.py, which imports
# render.py), accuracy (and plot_accuracy.py, which it runs), the sweep workflow.
install(PROGRAMS scripts/plot.py scripts/render.py scripts/snapshot.py scripts/accuracy.py
  scripts/plot_accuracy.py DESTINATION ${SPHEROSHEAR_INSTALL_SCRIPTSDIR})
install(DIRECTORY scripts/sweep DESTINATION ${SPHEROSHEAR_INSTALL_SCRIPTSDIR}
  PATTERN __pycache__ EXCLUDE)

# The Python package (host/python/, docs/python.md): on by default where
# pybind11 is installed (Debian: pybind11-dev, python3-pybind11). Its
# extension links spheroshear_core, which is then compiled as position
# independent code.
# The system's interpreter, for which Debian's numpy, pytest and pybind11 are
# installed (the CLI runs its scripts with it too), unless one is named.
if(NOT Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "The Python of the package spheroshear")
endif()
find_package(Python 3 QUIET COMPONENTS Interpreter Development.Module)
if(Python_FOUND)
  find_package(pybind11 CONFIG QUIET)
endif()
# Off by default in the sanitizer, fuzz and offload builds: an instrumented
# extension does not load into an uninstrumented interpreter, and those
# builds test the engine, not the bindings.
if(pybind11_FOUND AND NOT SPHEROSHEAR_SANITIZE AND NOT SPHEROSHEAR_FUZZ AND NOT SPHEROSHEAR_ENABLE_OFFLOAD)
  set(SPHEROSHEAR_PYTHON_DEFAULT ON)
else()
  set(SPHEROSHEAR_PYTHON_DEFAULT OFF)
endif()
option(SPHEROSHEAR_BUILD_PYTHON "Build the Python package spheroshear (pybind11)" ${SPHEROSHEAR_PYTHON_DEFAULT})
if(SPHEROSHEAR_BUILD_PYTHON)
  if(NOT pybind11_FOUND)
    message(FATAL_ERROR "SPHEROSHEAR_BUILD_PYTHON needs pybind11 and Python's headers (scripts/setup-deps)")
  endif()
  set_target_properties(spheroshear_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
  # Nothing interposes the library's functions, so -fPIC need not keep the
  # compiler from inlining them (its default under -fPIC): the code of the
  # CLI's binary stays that of a position-dependent build.
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    target_compile_options(spheroshear_core PRIVATE -fno-semantic-interposition)
  endif()
  add_subdirectory(host/python)
endif()

if(SPHEROSHEAR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  if(SPHEROSHEAR_BUILD_PYTHON)
    add_subdirectory(tests/python)
  endif()
endif()
if(SPHEROSHEAR_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(SPHEROSHEAR_FUZZ)
  enable_testing()
  add_subdirectory(tests/fuzz)
endif()

message(STATUS "spheroshear ${PROJECT_VERSION} (${SPHEROSHEAR_GIT_COMMIT}): build type ${CMAKE_BUILD_TYPE}, "
  "native=${SPHEROSHEAR_NATIVE}, kokkos=${SPHEROSHEAR_ENABLE_KOKKOS}, offload=${SPHEROSHEAR_ENABLE_OFFLOAD}, tests=${SPHEROSHEAR_BUILD_TESTS}, "
  "bench=${SPHEROSHEAR_BUILD_BENCH}, python=${SPHEROSHEAR_BUILD_PYTHON}")
