# pytest on the Python package (label `python`): the package from the build
# tree (PYTHONPATH), the CLI binary for the byte comparisons.
add_test(NAME python_pytest
  COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR})
set_tests_properties(python_pytest PROPERTIES LABELS python TIMEOUT 900
  ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;SPHEROSHEAR_BUILD_DIR=${CMAKE_BINARY_DIR};SPHEROSHEAR_BINARY=$<TARGET_FILE:spheroshear>;SPHEROSHEAR_SOURCE_DIR=${CMAKE_SOURCE_DIR};MPLBACKEND=Agg")
