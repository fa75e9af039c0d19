# The Python module's tests (included from python/CMakeLists.txt with
# POSEGRAFT_BUILD_PYTHON=ON): run by ${Python3_EXECUTABLE} with build/python on PYTHONPATH.

# The C++ Pipeline loop the tests and python/bench_repair.py compare the module with.
add_executable(posegraft-python-reference reference_repair.cpp)
target_link_libraries(posegraft-python-reference PRIVATE posegraft::posegraft)
target_include_directories(posegraft-python-reference PRIVATE ${PROJECT_SOURCE_DIR}/examples)
target_compile_options(posegraft-python-reference PRIVATE -Wall -Wextra -Wpedantic -Werror)

if(POSEGRAFT_BUILD_TESTS)
  # The module's loop (python/clip_loop.hpp) in C++: no allocation, the bits of process().
  add_executable(posegraft-test-python_clip_loop test_clip_loop.cpp)
  target_link_libraries(posegraft-test-python_clip_loop PRIVATE posegraft_catch_main)
  target_include_directories(posegraft-test-python_clip_loop PRIVATE ${PROJECT_SOURCE_DIR}/examples)
  target_compile_options(posegraft-test-python_clip_loop PRIVATE -Wall -Wextra -Wpedantic -Werror)
  add_test(NAME python_clip_loop COMMAND posegraft-test-python_clip_loop)

  set(posegraft_python_env
    PYTHONPATH=${PROJECT_BINARY_DIR}/python
    POSEGRAFT_SAMPLE_DATA_DIR=${POSEGRAFT_SAMPLE_DATA_DIR}
    POSEGRAFT_PYTHON_REFERENCE=$<TARGET_FILE:posegraft-python-reference>
    POSEGRAFT_PYTHON_EXAMPLES=${PROJECT_SOURCE_DIR}/python/examples
    MPLBACKEND=Agg)
  if(TARGET posegraft-repair)
    list(APPEND posegraft_python_env POSEGRAFT_REPAIR=$<TARGET_FILE:posegraft-repair>)
  endif()
  foreach(name module example)
    add_test(NAME python_${name} COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_${name}.py -v)
    set_tests_properties(python_${name} PROPERTIES
      ENVIRONMENT "${posegraft_python_env}"
      WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  endforeach()
  if(POSEGRAFT_INSTALL)
    add_test(NAME python_installed
      COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/installed
        -DPYTHON=${Python3_EXECUTABLE} -DINSTALL_DIR=${POSEGRAFT_PYTHON_INSTALL_DIR} -DVERSION=${PROJECT_VERSION}
        -P ${CMAKE_CURRENT_SOURCE_DIR}/run_installed.cmake)
  endif()
endif()
