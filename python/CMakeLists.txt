# The posegraft Python module (docs/python.md): pybind11 and numpy, Debian's packages
# pybind11-dev python3-dev python3-numpy (python3-matplotlib for the example script).
# Built into <build>/python; `cmake --install` puts it into POSEGRAFT_PYTHON_INSTALL_DIR.

# The interpreter: the first python3 that imports numpy. A python3 earlier on PATH without
# numpy (pyenv, a bare virtualenv) would otherwise win and every test would fail at import.
# -DPython3_EXECUTABLE=... chooses one by hand.
if(NOT Python3_EXECUTABLE AND CMAKE_VERSION VERSION_GREATER_EQUAL 3.25)
  function(posegraft_python_has_numpy result candidate)
    execute_process(COMMAND ${candidate} -c "import numpy" RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
    if(NOT rc EQUAL 0)
      set(${result} FALSE PARENT_SCOPE)
    endif()
  endfunction()
  find_program(POSEGRAFT_PYTHON_WITH_NUMPY NAMES python3 VALIDATOR posegraft_python_has_numpy)
  if(POSEGRAFT_PYTHON_WITH_NUMPY)
    set(Python3_EXECUTABLE ${POSEGRAFT_PYTHON_WITH_NUMPY})
  endif()
endif()
find_package(Python3 3.7 REQUIRED COMPONENTS Interpreter Development.Module)
execute_process(COMMAND ${Python3_EXECUTABLE} -c "import numpy" RESULT_VARIABLE posegraft_numpy_rc OUTPUT_QUIET ERROR_QUIET)
if(NOT posegraft_numpy_rc EQUAL 0)
  message(FATAL_ERROR "posegraft: POSEGRAFT_BUILD_PYTHON needs numpy for ${Python3_EXECUTABLE} "
                      "(on Debian: apt-get install python3-numpy; or pass -DPython3_EXECUTABLE=...)")
endif()
find_package(pybind11 2.6 CONFIG)
if(NOT pybind11_FOUND)
  message(FATAL_ERROR "posegraft: POSEGRAFT_BUILD_PYTHON needs pybind11 (on Debian: apt-get install pybind11-dev python3-dev)")
endif()

# NO_EXTRAS: no link-time optimisation or stripping (a build of a few seconds less on a
# shared machine; the loop is one function of one translation unit either way).
pybind11_add_module(posegraft_python MODULE NO_EXTRAS posegraft_module.cpp)
set_target_properties(posegraft_python PROPERTIES
  OUTPUT_NAME posegraft
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python
  CXX_VISIBILITY_PRESET hidden)
target_link_libraries(posegraft_python PRIVATE posegraft::posegraft)
# examples/support: building a database from BVH folders and reading a Kinect v2
# recording exactly as posegraft-repair does.
target_include_directories(posegraft_python PRIVATE ${PROJECT_SOURCE_DIR}/examples)
target_compile_definitions(posegraft_python PRIVATE POSEGRAFT_VERSION="${PROJECT_VERSION}")
target_compile_options(posegraft_python PRIVATE -Wall -Wextra -Wpedantic -Werror)

if(POSEGRAFT_INSTALL)
  # <prefix>/lib/python3.X/dist-packages on Debian (on its sys.path for /usr/local and /usr),
  # site-packages elsewhere.
  execute_process(COMMAND ${Python3_EXECUTABLE} -c
    "import sysconfig; print('dist-packages' if sysconfig.get_paths()['platlib'].endswith('dist-packages') else 'site-packages')"
    OUTPUT_VARIABLE posegraft_site OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(POSEGRAFT_PYTHON_INSTALL_DIR
    ${CMAKE_INSTALL_LIBDIR}/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/${posegraft_site}
    CACHE STRING "Where cmake --install puts the Python module (relative to the prefix, or absolute)")
  install(TARGETS posegraft_python LIBRARY DESTINATION ${POSEGRAFT_PYTHON_INSTALL_DIR})
endif()

# The C++ reference loop (the tests and bench_repair.py compare the module with it) and
# the ctest tests of the module.
add_subdirectory(${PROJECT_SOURCE_DIR}/tests/python ${PROJECT_BINARY_DIR}/tests/python)
