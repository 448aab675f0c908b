# One executable per test source; the file-name prefix is its ctest label:
# unit_*, physics_*, equivalence_*, regression_*. Test names start with the
# executable's name ("equivalence_engine.Equivalence.TinySystems"), so one
# program's tests can be selected with ctest -R '^equivalence_engine\.'.
# physics_stability (the model's singular and extreme configurations) also
# carries the label `stability`: ctest -L stability.
find_package(GTest REQUIRED)
include(GoogleTest)
file(GLOB SPHEROSHEAR_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${SPHEROSHEAR_TEST_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  string(REGEX MATCH "^[a-z]+" label ${name})
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE spheroshear_core GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    SPHEROSHEAR_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    SPHEROSHEAR_BINARY="$<TARGET_FILE:spheroshear>")
  add_dependencies(${name} spheroshear)
  gtest_discover_tests(${name} TEST_PREFIX "${name}." PROPERTIES LABELS ${label} DISCOVERY_TIMEOUT 60)
  if(name STREQUAL "physics_stability")
    # A list cannot pass through gtest_discover_tests' PROPERTIES, so a ctest
    # include file, read after the discovered tests, relabels them.
    set(relabel ${CMAKE_CURRENT_BINARY_DIR}/${name}_labels.cmake)
    file(WRITE ${relabel} "foreach(t IN LISTS ${name}_TESTS)\n"
                          "  set_tests_properties(\"\${t}\" PROPERTIES LABELS \"${label};stability\")\n"
                          "endforeach()\n")
    set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${relabel})
  endif()
endforeach()

# The packs of kernels/simd.hpp without the intrinsics: the portable arrays
# that a CPU without AVX-512 runs must pass the same lane-by-lane tests.
add_executable(unit_simd_portable unit_simd.cpp)
# The header alone, with the project's flags: the library's objects were
# built with the intrinsic packs (a second definition of the same names), and
# the kernels target would bring the OpenMP and offload options this test
# does not need.
target_include_directories(unit_simd_portable PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(unit_simd_portable PRIVATE spheroshear_flags GTest::gtest GTest::gtest_main)
target_compile_definitions(unit_simd_portable PRIVATE SPHEROSHEAR_NO_INTRINSICS)
gtest_discover_tests(unit_simd_portable TEST_PREFIX "unit_simd_portable." PROPERTIES LABELS unit DISCOVERY_TIMEOUT 60)

# A sweep through Snakemake, end to end: interrupted, resumed, aggregated
# (label `sweep`; exit 77 = skipped, only when snakemake is not installed).
add_test(NAME sweep_snakemake
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/sweep_snakemake.sh $<TARGET_FILE:spheroshear>)
set_tests_properties(sweep_snakemake PROPERTIES LABELS sweep SKIP_RETURN_CODE 77 TIMEOUT 300 PROCESSORS 2)
# Sweeps through the shipped Slurm profile on a private one-node Slurm
# cluster, from a copy installed into the test's directory (label `slurm`,
# tests/slurm; 77 = skipped, only when the Slurm packages cannot be
# installed). It takes both cores' worth of jobs.
add_test(NAME slurm_sweep
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/slurm/sweep_slurm.sh ${CMAKE_SOURCE_DIR} ${CMAKE_BINARY_DIR})
set_tests_properties(slurm_sweep PROPERTIES LABELS slurm SKIP_RETURN_CODE 77 TIMEOUT 900 PROCESSORS 2)
# The table of docs/reproduction.md from short real runs (label `unit`).
add_test(NAME reproduction_table
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/reproduction_table.sh $<TARGET_FILE:spheroshear> ${CMAKE_SOURCE_DIR})
set_tests_properties(reproduction_table PROPERTIES LABELS unit TIMEOUT 120)
add_test(NAME integrator_check
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/integrator_check.sh $<TARGET_FILE:spheroshear> ${CMAKE_SOURCE_DIR})
set_tests_properties(integrator_check PROPERTIES LABELS unit TIMEOUT 120)
add_test(NAME s2_maximum COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/s2_maximum.sh ${CMAKE_SOURCE_DIR})
set_tests_properties(s2_maximum PROPERTIES LABELS unit TIMEOUT 60)
add_test(NAME reproduction_campaign COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/reproduction_campaign.sh $<TARGET_FILE:spheroshear> ${CMAKE_SOURCE_DIR})
set_tests_properties(reproduction_campaign PROPERTIES LABELS unit TIMEOUT 300)

# Every example scene validates and every example sweep file expands (the
# commands the docs print must run).
add_test(NAME examples_valid
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/examples_valid.sh $<TARGET_FILE:spheroshear> ${CMAKE_SOURCE_DIR})
set_tests_properties(examples_valid PROPERTIES LABELS unit TIMEOUT 600)

# The include layers of host/ and kernels/ (docs/ARCHITECTURE.md, "Layers"):
# no include of a higher or sibling folder (label `unit`).
add_test(NAME unit_layers
  COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_SOURCE_DIR} -P ${CMAKE_CURRENT_SOURCE_DIR}/layers.cmake)
set_tests_properties(unit_layers PROPERTIES LABELS unit TIMEOUT 60)

# Sanitizer builds (cmake/Sanitizers.cmake): every test also gets LABEL sanitize.
if(SPHEROSHEAR_SANITIZED)
  set_property(DIRECTORY APPEND PROPERTY LABELS sanitize)
endif()
# The fuzz harnesses replay their regression inputs here too (tests/fuzz).
if(NOT SPHEROSHEAR_FUZZ)
  add_subdirectory(fuzz)
endif()
