# The Python package `mlsr` (docs/python.md): the compiled core `mlsr._core` (pybind11) and
# the pure-Python part in mlsr/. In the build tree the package is assembled in
# ${CMAKE_BINARY_DIR}/python, so that `PYTHONPATH=build/python python3 -c "import mlsr"`
# works; `cmake --install` puts it into the interpreter's site directory under the prefix.
file(GLOB MLSR_PYTHON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
pybind11_add_module(mlsr_python MODULE NO_EXTRAS ${MLSR_PYTHON_SOURCES})  # NO_EXTRAS: no LTO (link time)
target_link_libraries(mlsr_python PRIVATE mlsr::common mlsr::synth mlsr::verify)
target_include_directories(mlsr_python PRIVATE ${CMAKE_SOURCE_DIR})
set(MLSR_PYTHON_PACKAGE_DIR ${CMAKE_BINARY_DIR}/python/mlsr)
set_target_properties(mlsr_python PROPERTIES OUTPUT_NAME _core LIBRARY_OUTPUT_DIRECTORY ${MLSR_PYTHON_PACKAGE_DIR})

file(GLOB MLSR_PYTHON_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/mlsr/*)
add_custom_target(mlsr_python_package ALL
  COMMAND ${CMAKE_COMMAND} -E make_directory ${MLSR_PYTHON_PACKAGE_DIR}
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${MLSR_PYTHON_FILES} ${MLSR_PYTHON_PACKAGE_DIR}
  DEPENDS ${MLSR_PYTHON_FILES} COMMENT "Python package mlsr in ${CMAKE_BINARY_DIR}/python")
add_dependencies(mlsr_python mlsr_python_package)

# The site directory relative to the prefix: Debian's interpreter reads
# <prefix>/lib/python3.X/dist-packages (for /usr/local), others site-packages.
if(Python3_SITEARCH MATCHES "dist-packages")
  set(site_name dist-packages)
else()
  set(site_name site-packages)
endif()
set(MLSR_PYTHON_INSTALL_DIR "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/${site_name}"
    CACHE STRING "Where `cmake --install` puts the Python package, relative to the prefix")
install(TARGETS mlsr_python LIBRARY DESTINATION ${MLSR_PYTHON_INSTALL_DIR}/mlsr)
install(FILES ${MLSR_PYTHON_FILES} DESTINATION ${MLSR_PYTHON_INSTALL_DIR}/mlsr)
