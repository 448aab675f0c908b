# Sanitizer and fuzzing builds (docs/ARCHITECTURE.md, "Sanitizers and fuzzing").
#
# SPHEROSHEAR_SANITIZE is a comma- or semicolon-separated list handed to
# -fsanitize= for every target (compile and link), e.g. "address,undefined"
# or "thread". Errors are fatal (-fno-sanitize-recover=all): a test that
# trips a sanitizer fails instead of printing and carrying on.
# SPHEROSHEAR_FUZZ builds the libFuzzer targets of tests/fuzz (clang only);
# it implies address,undefined unless SPHEROSHEAR_SANITIZE says otherwise.
#
# ThreadSanitizer and OpenMP: libgomp is not instrumented, so its barriers
# look like races to TSan. The tsan preset uses clang with LLVM's libomp,
# whose OMPT interface lets the archer tool (libarcher.so, loaded through
# OMP_TOOL_LIBRARIES) tell TSan about OpenMP synchronisation.
set(SPHEROSHEAR_SANITIZE "" CACHE STRING
    "Sanitizers for every target, e.g. address,undefined or thread (empty: none)")
option(SPHEROSHEAR_FUZZ "Build the libFuzzer targets in tests/fuzz (clang)" OFF)

if(SPHEROSHEAR_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "SPHEROSHEAR_FUZZ=ON needs clang (libFuzzer), e.g. "
                        "-DCMAKE_CXX_COMPILER=clang++-14; this is ${CMAKE_CXX_COMPILER_ID}")
  endif()
  if(NOT SPHEROSHEAR_SANITIZE)
    set(SPHEROSHEAR_SANITIZE "address,undefined")
  endif()
endif()

string(REPLACE ";" "," _sph_sanitize "${SPHEROSHEAR_SANITIZE}")
if(_sph_sanitize)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "^(Clang|GNU)$")
    message(FATAL_ERROR "SPHEROSHEAR_SANITIZE needs clang or g++")
  endif()
  if(_sph_sanitize MATCHES "thread" AND _sph_sanitize MATCHES "address")
    message(FATAL_ERROR "SPHEROSHEAR_SANITIZE: thread and address cannot be combined")
  endif()
  set(_sph_san_flags -fsanitize=${_sph_sanitize} -fno-sanitize-recover=all
                     -fno-omit-frame-pointer -g)
  if(SPHEROSHEAR_FUZZ)
    # Coverage instrumentation everywhere; -fsanitize=fuzzer (the driver
    # with main) only on the fuzz executables, tests/fuzz/CMakeLists.txt.
    list(APPEND _sph_san_flags -fsanitize=fuzzer-no-link)
  endif()
  add_compile_options(${_sph_san_flags})
  add_link_options(-fsanitize=${_sph_sanitize})
  message(STATUS "sanitizers: ${_sph_sanitize}, fuzz targets: ${SPHEROSHEAR_FUZZ}")
endif()
set(SPHEROSHEAR_SANITIZED "${_sph_sanitize}")
