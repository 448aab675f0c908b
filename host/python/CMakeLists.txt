# The Python package spheroshear (host/python/README.md): the extension
# module _core (module.cpp, on spheroshear_core) beside the package's .py
# files in ${CMAKE_BINARY_DIR}/python/spheroshear, importable from there
# (PYTHONPATH=build/python) and installed into the prefix's site-packages.
pybind11_add_module(spheroshear_python MODULE module.cpp)
target_link_libraries(spheroshear_python PRIVATE spheroshear_core)
target_compile_definitions(spheroshear_python PRIVATE
  SPHEROSHEAR_VERSION="${PROJECT_VERSION}" SPHEROSHEAR_GIT_COMMIT="${SPHEROSHEAR_GIT_COMMIT}")
set(SPHEROSHEAR_PYTHON_PACKAGE_DIR ${CMAKE_BINARY_DIR}/python/spheroshear)
set_target_properties(spheroshear_python PROPERTIES
  OUTPUT_NAME _core
  LIBRARY_OUTPUT_DIRECTORY ${SPHEROSHEAR_PYTHON_PACKAGE_DIR}
  # libomp lives outside the loader's default path (/usr/lib/llvm-14/lib).
  INSTALL_RPATH_USE_LINK_PATH ON)
file(GLOB SPHEROSHEAR_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/spheroshear/*.py)
set(copied "")
foreach(src ${SPHEROSHEAR_PYTHON_SOURCES})
  get_filename_component(name ${src} NAME)
  add_custom_command(OUTPUT ${SPHEROSHEAR_PYTHON_PACKAGE_DIR}/${name}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${src} ${SPHEROSHEAR_PYTHON_PACKAGE_DIR}/${name}
    DEPENDS ${src} VERBATIM)
  list(APPEND copied ${SPHEROSHEAR_PYTHON_PACKAGE_DIR}/${name})
endforeach()
add_custom_target(spheroshear_python_files ALL DEPENDS ${copied})
add_dependencies(spheroshear_python spheroshear_python_files)

# The prefix's site-packages (the posix_prefix scheme: PREFIX/lib/pythonX.Y/
# site-packages), relative so that `cmake --install --prefix P` follows P.
if(NOT SPHEROSHEAR_PYTHON_INSTALL_DIR)
  set(SPHEROSHEAR_PYTHON_INSTALL_DIR
    lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/site-packages)
endif()
set(SPHEROSHEAR_PYTHON_INSTALL_DIR ${SPHEROSHEAR_PYTHON_INSTALL_DIR} CACHE STRING
  "Where cmake --install puts the package spheroshear, relative to the prefix")
install(TARGETS spheroshear_python LIBRARY DESTINATION ${SPHEROSHEAR_PYTHON_INSTALL_DIR}/spheroshear)
install(FILES ${SPHEROSHEAR_PYTHON_SOURCES} DESTINATION ${SPHEROSHEAR_PYTHON_INSTALL_DIR}/spheroshear)
