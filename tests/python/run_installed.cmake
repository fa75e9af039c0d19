# Installs the build tree into a scratch prefix and imports the installed Python module
# from there (not from the build tree): `cmake --install` carries the module.
# Inputs: BUILD_DIR, WORK_DIR, PYTHON (the interpreter), INSTALL_DIR (the module's folder
# below the prefix, POSEGRAFT_PYTHON_INSTALL_DIR), VERSION. COMMAND_ERROR_IS_FATAL needs CMake 3.19.
file(REMOVE_RECURSE ${WORK_DIR})
set(prefix ${WORK_DIR}/prefix)
execute_process(COMMAND ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${prefix} OUTPUT_QUIET COMMAND_ERROR_IS_FATAL ANY)
set(ENV{PYTHONPATH} ${prefix}/${INSTALL_DIR})
execute_process(COMMAND ${PYTHON} -c "import posegraft; print(posegraft.__version__, posegraft.__file__)"
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err OUTPUT_STRIP_TRAILING_WHITESPACE)
if(NOT rc EQUAL 0 OR NOT out MATCHES "^${VERSION} ${prefix}/${INSTALL_DIR}/posegraft")
  message(FATAL_ERROR "the installed module does not import from ${prefix}/${INSTALL_DIR}: exit ${rc}, '${out}', '${err}'")
endif()
message(STATUS "posegraft ${out}")
