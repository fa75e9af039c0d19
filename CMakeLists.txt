cmake_minimum_required(VERSION 3.18)
project(posegraft VERSION 0.1.0 DESCRIPTION "Repair depth-sensor skeletons by grafting joints from motion capture" LANGUAGES CXX)

if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(POSEGRAFT_TOP_LEVEL ON)
else()
  set(POSEGRAFT_TOP_LEVEL OFF)
endif()

option(POSEGRAFT_BUILD_TESTS "Build posegraft's tests" ${POSEGRAFT_TOP_LEVEL})
option(POSEGRAFT_BUILD_EXAMPLES "Build posegraft's examples and tools" ${POSEGRAFT_TOP_LEVEL})
option(POSEGRAFT_BUILD_BENCH "Build posegraft's benchmarks" ${POSEGRAFT_TOP_LEVEL})
option(POSEGRAFT_INSTALL "Generate posegraft's install target" ON)
# The Python module (python/, docs/python.md): off unless asked for, so that a plain
# build needs neither pybind11 nor Python's headers.
option(POSEGRAFT_BUILD_PYTHON "Build the posegraft Python module (pybind11, numpy)" OFF)

if(POSEGRAFT_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# --- dependencies (Debian: libglm-dev; optional libflann-dev, liblz4-dev) ----------
find_package(glm CONFIG REQUIRED)
# FLANN is optional: only runtime/search_flann.hpp (the FLANN-backed search policies the
# benchmarks compare) uses it, and nothing the umbrella header includes does. Its C++ API
# is header-only, but its serialisation code calls LZ4 and Debian's flann config does not
# say so. posegraft::flann carries FLANN's include directory and the LZ4 link dependency;
# link it beside posegraft::posegraft to use search_flann.hpp. The same block is written
# into the installed package config. This project's tests and benchmarks need it.
set(POSEGRAFT_FLANN_BLOCK [=[
if(NOT TARGET posegraft::flann)
  find_package(flann CONFIG QUIET)
  find_library(POSEGRAFT_LZ4_LIBRARY NAMES lz4 liblz4)
  if(flann_FOUND AND TARGET flann::flann_cpp AND POSEGRAFT_LZ4_LIBRARY)
    get_target_property(_posegraft_flann_include flann::flann_cpp INTERFACE_INCLUDE_DIRECTORIES)
    add_library(posegraft::flann INTERFACE IMPORTED GLOBAL)
    set_target_properties(posegraft::flann PROPERTIES
      INTERFACE_INCLUDE_DIRECTORIES "${_posegraft_flann_include}"
      INTERFACE_LINK_LIBRARIES "${POSEGRAFT_LZ4_LIBRARY}")
    unset(_posegraft_flann_include)
  endif()
endif()
]=])
cmake_language(EVAL CODE "${POSEGRAFT_FLANN_BLOCK}")
if(NOT TARGET posegraft::flann AND POSEGRAFT_TOP_LEVEL AND (POSEGRAFT_BUILD_TESTS OR POSEGRAFT_BUILD_BENCH))
  message(FATAL_ERROR "posegraft: the tests and benchmarks need FLANN and LZ4 "
                      "(on Debian: apt-get install libflann-dev liblz4-dev)")
endif()

# --- the library ----------------------------------------------------------------
# posegraft::posegraft: the runtime and setup headers (posegraft.hpp and what it includes).
add_library(posegraft INTERFACE)
add_library(posegraft::posegraft ALIAS posegraft)
target_compile_features(posegraft INTERFACE cxx_std_17)
# compat/: the header paths of before 0.2 (posegraft/pipeline.hpp, posegraft/io/bvh.hpp, ...),
# each a forwarder to its header in include/ until 1.0. Installed into the same directory.
target_include_directories(posegraft INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/compat>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(posegraft INTERFACE glm::glm)

# posegraft::tools: what the tools are made of and an engine never needs (posegraft/tools.hpp:
# the HTML player, the fault injector, the error metric, posegraft-repair's STATES/LABELS
# tables). Same include directory; a separate target so that linking it says so.
add_library(posegraft_tools INTERFACE)
add_library(posegraft::tools ALIAS posegraft_tools)
set_target_properties(posegraft_tools PROPERTIES EXPORT_NAME tools)
target_link_libraries(posegraft_tools INTERFACE posegraft)

# --- install + find_package(posegraft) -------------------------------------------
if(POSEGRAFT_INSTALL)
  set(POSEGRAFT_CMAKE_DIR ${CMAKE_INSTALL_DATADIR}/cmake/posegraft)
  install(DIRECTORY include/posegraft compat/posegraft DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(TARGETS posegraft posegraft_tools EXPORT posegraft-targets)
  install(EXPORT posegraft-targets NAMESPACE posegraft:: DESTINATION ${POSEGRAFT_CMAKE_DIR})
  file(CONFIGURE OUTPUT ${PROJECT_BINARY_DIR}/posegraft-config.cmake CONTENT [=[
# posegraft package configuration (generated)
include(CMakeFindDependencyMacro)
find_dependency(glm CONFIG)
include("${CMAKE_CURRENT_LIST_DIR}/posegraft-targets.cmake")
# Optional: posegraft::flann, for posegraft/runtime/search_flann.hpp (FLANN + LZ4).
@POSEGRAFT_FLANN_BLOCK@
]=] @ONLY)
  write_basic_package_version_file(${PROJECT_BINARY_DIR}/posegraft-config-version.cmake
    COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
  install(FILES ${PROJECT_BINARY_DIR}/posegraft-config.cmake ${PROJECT_BINARY_DIR}/posegraft-config-version.cmake
    DESTINATION ${POSEGRAFT_CMAKE_DIR})
endif()

# --- project's own targets ---------------------------------------------------------
# Sample data carried by the project (a fresh clone has no ../shared).
set(POSEGRAFT_SAMPLE_DATA_DIR ${PROJECT_SOURCE_DIR}/examples/data)
# The full shared data set, when this checkout sits beside it (optional).
get_filename_component(POSEGRAFT_SHARED_DATA_DIR ${PROJECT_SOURCE_DIR}/../shared/data ABSOLUTE)

if(POSEGRAFT_TOP_LEVEL)
  set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
endif()

# Testing is enabled before examples/ so that tests registered next to an example
# (OpenNI2 playback) are seen; examples/ comes before tests/ because the tool tests
# there depend on the example targets.
if(POSEGRAFT_BUILD_TESTS)
  enable_testing()
endif()
if(POSEGRAFT_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(POSEGRAFT_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(POSEGRAFT_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(POSEGRAFT_BUILD_PYTHON)
  add_subdirectory(python)
endif()
