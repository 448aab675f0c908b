find_package(benchmark REQUIRED)
file(GLOB SPHEROSHEAR_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${SPHEROSHEAR_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE spheroshear_core benchmark::benchmark)
  target_compile_definitions(${name} PRIVATE SPHEROSHEAR_GIT_COMMIT="${SPHEROSHEAR_GIT_COMMIT}")
endforeach()

# The runtime's fork/join and barrier costs, also against g++'s libgomp when
# the project links LLVM's libomp (cmake/OpenMPRuntime.cmake).
if(TARGET OpenMP::OpenMP_CXX AND _sph_libomp)
  add_executable(bench_runtime_gomp bench_runtime.cpp)
  target_link_libraries(bench_runtime_gomp PRIVATE OpenMP::OpenMP_CXX benchmark::benchmark Threads::Threads)
  target_include_directories(bench_runtime_gomp PRIVATE ${PROJECT_SOURCE_DIR})
endif()

# A brief run of the small cases, so ctest notices a bench that no longer runs
# and a roofline probe whose forces disagree with the engine's (it reports
# the error instead of a time; Google Benchmark still exits 0, hence the
# expression). Speed is not asserted.
if(SPHEROSHEAR_BUILD_TESTS)
  add_test(NAME bench_smoke COMMAND bench_engine --benchmark_filter=^Smoke/ --benchmark_min_time=0.01)
  set_tests_properties(bench_smoke PROPERTIES LABELS unit TIMEOUT 60 FAIL_REGULAR_EXPRESSION "ERROR OCCURRED")
endif()
