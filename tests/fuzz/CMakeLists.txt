# Fuzz harnesses of the readers (tests/fuzz/README.md).
#
# With SPHEROSHEAR_FUZZ=ON (clang, scripts/run-fuzz): one libFuzzer program
# per target, fuzz_<target>, and ctest tests with LABEL fuzz: a bounded run
# of each (SPHEROSHEAR_FUZZ_SECONDS) over the seed corpus, and a replay of
# the saved regression inputs.
# Otherwise (any compiler): fuzz_replay_<target> replays the regression
# inputs and the seed corpus through the same harness, LABEL unit.
set(SPHEROSHEAR_FUZZ_TARGETS scene checkpoint gsd)
set(_fuzz_dir ${CMAKE_CURRENT_SOURCE_DIR})

if(SPHEROSHEAR_FUZZ)
  set(SPHEROSHEAR_FUZZ_SECONDS 50 CACHE STRING "Length of each bounded fuzzing run (ctest -L fuzz)")
  # Only the readers' layers (base, io, scene; none includes the engine), so
  # that the fuzz build stays small; whole folders, so that a file added to
  # one of them is in.
  file(GLOB _fuzz_io_sources CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/host/base/*.cpp
       ${CMAKE_SOURCE_DIR}/host/io/*.cpp ${CMAKE_SOURCE_DIR}/host/scene/*.cpp)
  # An interface source of the OpenMP target already (CMakeLists.txt).
  list(FILTER _fuzz_io_sources EXCLUDE REGEX ".*/host/base/openmp_registration\\.cpp$")
  add_library(spheroshear_fuzz_io STATIC ${_fuzz_io_sources})
  target_link_libraries(spheroshear_fuzz_io PUBLIC spheroshear_kernels
    tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json Eigen3::Eigen ZLIB::ZLIB)
  foreach(t ${SPHEROSHEAR_FUZZ_TARGETS})
    add_executable(fuzz_${t} fuzz_${t}.cpp)
    target_link_libraries(fuzz_${t} PRIVATE spheroshear_fuzz_io)
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
    set(_work ${CMAKE_CURRENT_BINARY_DIR}/work/${t})
    set(_dict)
    if(EXISTS ${_fuzz_dir}/${t}.dict)
      set(_dict -dict=${_fuzz_dir}/${t}.dict)
    endif()
    # -malloc_limit_mb: an allocation sized by a field of the input, not by
    # its length, is reported as a bug; -timeout: so is a hang.
    set(_opts -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=256 -max_len=65536
              -print_final_stats=1 ${_dict})
    add_test(NAME fuzz.${t}.regressions
      COMMAND fuzz_${t} -runs=0 ${_opts} ${_fuzz_dir}/regressions/${t} ${_fuzz_dir}/corpus/${t})
    # The first corpus directory collects what the run finds (in the build
    # directory); crashes go to work/<target>/artifacts/.
    add_test(NAME fuzz.${t}.run
      COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1
              $<TARGET_FILE:fuzz_${t}> -max_total_time=${SPHEROSHEAR_FUZZ_SECONDS}
              -artifact_prefix=${_work}/artifacts/ ${_opts}
              ${_work}/corpus ${_fuzz_dir}/corpus/${t} ${_fuzz_dir}/regressions/${t})
    set_tests_properties(fuzz.${t}.regressions fuzz.${t}.run PROPERTIES LABELS "fuzz;sanitize")
    set_tests_properties(fuzz.${t}.run PROPERTIES TIMEOUT 600 FIXTURES_REQUIRED fuzz_${t}_dirs)
    add_test(NAME fuzz.${t}.dirs COMMAND ${CMAKE_COMMAND} -E make_directory
             ${_work}/corpus ${_work}/artifacts)
    set_tests_properties(fuzz.${t}.dirs PROPERTIES LABELS "fuzz" FIXTURES_SETUP fuzz_${t}_dirs)
  endforeach()
else()
  foreach(t ${SPHEROSHEAR_FUZZ_TARGETS})
    add_executable(fuzz_replay_${t} fuzz_${t}.cpp replay_main.cpp)
    target_link_libraries(fuzz_replay_${t} PRIVATE spheroshear_core)
    add_test(NAME fuzz_replay.${t}
      COMMAND fuzz_replay_${t} ${_fuzz_dir}/regressions/${t} ${_fuzz_dir}/corpus/${t})
    set_tests_properties(fuzz_replay.${t} PROPERTIES LABELS unit)
  endforeach()
endif()
