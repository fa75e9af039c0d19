# examples/openni2_avatar: OpenNI2 (live device or .oni recording) -> depth playback, and
# with NiTE2 tracked skeletons -> posegraft frames -> BVH. Added by examples/CMakeLists.txt.
#
#   POSEGRAFT_BUILD_OPENNI2_EXAMPLE  build it when OpenNI2 is found (default ON)
#   NITE2_ROOT                       NiTE2 folder (Include/NiTE.h, Redist/libNiTE2.so); the
#                                    NITE2_INCLUDE / NITE2_REDIST64 environment variables of
#                                    NiTE's installer are used too. Without NiTE2 the example
#                                    plays depth only and says how to enable tracking.
option(POSEGRAFT_BUILD_OPENNI2_EXAMPLE "Build examples/openni2_avatar when OpenNI2 is found" ON)
if(NOT POSEGRAFT_BUILD_OPENNI2_EXAMPLE)
  return()
endif()

# OpenNI2: Debian's libopenni2-dev puts OpenNI.h in <include>/openni2; upstream
# redistributables set OPENNI2_INCLUDE / OPENNI2_REDIST.
find_path(POSEGRAFT_OPENNI2_INCLUDE_DIR OpenNI.h PATH_SUFFIXES openni2 HINTS ENV OPENNI2_INCLUDE)
find_library(POSEGRAFT_OPENNI2_LIBRARY NAMES OpenNI2 HINTS ENV OPENNI2_REDIST)
if(NOT POSEGRAFT_OPENNI2_INCLUDE_DIR OR NOT POSEGRAFT_OPENNI2_LIBRARY)
  message(STATUS "posegraft: OpenNI2 not found (Debian: apt-get install libopenni2-dev): examples/openni2_avatar is not built")
  return()
endif()

set(NITE2_ROOT "" CACHE PATH "NiTE2 installation folder (holds Include/NiTE.h and Redist/libNiTE2.so)")
find_path(POSEGRAFT_NITE2_INCLUDE_DIR NiTE.h HINTS ${NITE2_ROOT}/Include ${NITE2_ROOT}/include ENV NITE2_INCLUDE)
find_library(POSEGRAFT_NITE2_LIBRARY NAMES NiTE2 HINTS ${NITE2_ROOT}/Redist ${NITE2_ROOT}/lib ENV NITE2_REDIST64 ENV NITE2_REDIST)

add_library(posegraft_openni2 INTERFACE)
target_include_directories(posegraft_openni2 SYSTEM INTERFACE ${POSEGRAFT_OPENNI2_INCLUDE_DIR})
target_link_libraries(posegraft_openni2 INTERFACE ${POSEGRAFT_OPENNI2_LIBRARY})

add_executable(posegraft-openni2-avatar openni2_avatar.cpp)
target_link_libraries(posegraft-openni2-avatar PRIVATE posegraft::tools posegraft_openni2)
target_compile_options(posegraft-openni2-avatar PRIVATE -Wall -Wextra)
if(POSEGRAFT_NITE2_INCLUDE_DIR AND POSEGRAFT_NITE2_LIBRARY)
  # openni2.hpp compiles its NiTE2 part when <NiTE.h> is on the include path.
  target_include_directories(posegraft-openni2-avatar SYSTEM PRIVATE ${POSEGRAFT_NITE2_INCLUDE_DIR})
  target_link_libraries(posegraft-openni2-avatar PRIVATE ${POSEGRAFT_NITE2_LIBRARY})
  message(STATUS "posegraft: openni2_avatar with NiTE2 skeleton tracking (${POSEGRAFT_NITE2_LIBRARY})")
else()
  message(STATUS "posegraft: openni2_avatar without NiTE2: it plays depth only. Skeleton tracking needs NiTE2 "
                 "(not packaged by Debian): configure with -DNITE2_ROOT=/path/to/NiTE-Linux-x64-2.2")
endif()

# Tests: playback of the sample recording (always present in examples/data), as a
# Catch2 program sharing the example's OpenNI2 code, and the example itself on it.
if(POSEGRAFT_BUILD_TESTS)
  find_package(Catch2 2 CONFIG REQUIRED)
  add_executable(posegraft-test-openni2_playback test_openni2_playback.cpp ${PROJECT_SOURCE_DIR}/tests/catch_main.cpp)
  target_link_libraries(posegraft-test-openni2_playback PRIVATE Catch2::Catch2 posegraft::tools posegraft_openni2)
  target_compile_definitions(posegraft-test-openni2_playback PRIVATE POSEGRAFT_SAMPLE_DATA_DIR="${POSEGRAFT_SAMPLE_DATA_DIR}")
  target_compile_options(posegraft-test-openni2_playback PRIVATE -Wall -Wextra -Wpedantic -Werror)
  add_test(NAME openni2_playback COMMAND posegraft-test-openni2_playback --order rand --rng-seed 20261213)
  add_test(NAME openni2_avatar_example
           COMMAND posegraft-openni2-avatar ${POSEGRAFT_SAMPLE_DATA_DIR}/openni2/eg_recording.8.oni --expect-frames 27)
  set_tests_properties(openni2_playback openni2_avatar_example PROPERTIES WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  # Under AddressSanitizer: libOpenNI2 leaves its drivers' allocations behind when it
  # unloads them at shutdown (thousands of blocks, all in the unloaded driver modules,
  # so no suppression can name them). Leak checking is turned off for these two
  # programs only; every other sanitizer check stays on.
  if(CMAKE_VERSION VERSION_GREATER_EQUAL 3.22)
    set_tests_properties(openni2_playback openni2_avatar_example PROPERTIES
      ENVIRONMENT_MODIFICATION "ASAN_OPTIONS=string_append::detect_leaks=0")
  else()
    set_tests_properties(openni2_playback openni2_avatar_example PROPERTIES ENVIRONMENT "ASAN_OPTIONS=detect_leaks=0")
  endif()
endif()
