# One executable per test source; the file-name prefix is its ctest label:
# unit_*, physics_*, equivalence_*, regression_*. Test names start with the
# executable's name ("equivalence_engine.Equivalence.TinySystems"), so one
# program's tests can be selected with ctest -R '^equivalence_engine\.'.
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
endforeach()

# Sanitizer builds (cmake/Sanitizers.cmake): every test also gets LABEL sanitize.
if(SPHEROSHEAR_SANITIZED)
  set_property(DIRECTORY APPEND PROPERTY LABELS sanitize)
endif()
# The fuzz harnesses replay their regression inputs here too (tests/fuzz).
if(NOT SPHEROSHEAR_FUZZ)
  add_subdirectory(fuzz)
endif()
