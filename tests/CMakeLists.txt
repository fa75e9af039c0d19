# Tests: every tests/test_*.cpp is one Catch2 executable and one ctest test, so
# test files stay independent and ctest -j runs them in parallel.
find_package(Catch2 2 CONFIG REQUIRED)

# Warnings are errors for everything the tests compile.
set(POSEGRAFT_TEST_WARNINGS -Wall -Wextra -Wpedantic -Werror)

add_library(posegraft_catch_main STATIC catch_main.cpp)
target_link_libraries(posegraft_catch_main PUBLIC Catch2::Catch2 posegraft::tools posegraft::flann)
target_compile_options(posegraft_catch_main PRIVATE ${POSEGRAFT_TEST_WARNINGS})
target_compile_definitions(posegraft_catch_main PUBLIC
  POSEGRAFT_SAMPLE_DATA_DIR="${POSEGRAFT_SAMPLE_DATA_DIR}"
  POSEGRAFT_SHARED_DATA_DIR="${POSEGRAFT_SHARED_DATA_DIR}"
  POSEGRAFT_TEST_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}"
  POSEGRAFT_TOOLS_DIR="${PROJECT_BINARY_DIR}/bin")
target_include_directories(posegraft_catch_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

file(GLOB POSEGRAFT_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src IN LISTS POSEGRAFT_TEST_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  string(REPLACE "test_" "" short ${name})
  add_executable(posegraft-test-${short} ${src})
  target_link_libraries(posegraft-test-${short} PRIVATE posegraft_catch_main)
  target_compile_options(posegraft-test-${short} PRIVATE ${POSEGRAFT_TEST_WARNINGS})
  add_test(NAME ${short} COMMAND posegraft-test-${short} --order rand --rng-seed 20261213)
  set_tests_properties(${short} PROPERTIES WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endforeach()
# The glTF route (tests/test_gltf_export.cpp) runs Debian's assimp-utils.
find_program(POSEGRAFT_ASSIMP_PROGRAM assimp)
if(NOT POSEGRAFT_ASSIMP_PROGRAM)
  set(POSEGRAFT_ASSIMP_PROGRAM "")
endif()
target_compile_definitions(posegraft-test-gltf_export PRIVATE POSEGRAFT_ASSIMP="${POSEGRAFT_ASSIMP_PROGRAM}")
# Several tracked people in parallel threads (tests/test_pipeline_model.cpp).
find_package(Threads REQUIRED)
target_link_libraries(posegraft-test-pipeline_model PRIVATE Threads::Threads)

# A measurement tool beside the tests (tests/tools): the tests' protocol headers and data.
function(posegraft_test_tool name source)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE posegraft::tools)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    POSEGRAFT_SAMPLE_DATA_DIR="${POSEGRAFT_SAMPLE_DATA_DIR}" POSEGRAFT_SHARED_DATA_DIR="${POSEGRAFT_SHARED_DATA_DIR}")
  target_compile_options(${name} PRIVATE ${POSEGRAFT_TEST_WARNINGS})
endfunction()

# The confidence stage's acceptance measurements at any operating point (not a test:
# docs/confidence.md, "What 0.5 % on every file would cost"); its run on the sample clips is.
posegraft_test_tool(posegraft-confidence-sweep tools/confidence_sweep.cpp)
add_test(NAME confidence_sweep_sample COMMAND posegraft-confidence-sweep --data ${POSEGRAFT_SAMPLE_DATA_DIR}/cmu jump_latch_max_s 0.3)
set_tests_properties(confidence_sweep_sample PROPERTIES
  PASS_REGULAR_EXPRESSION "^clean [0-9.]+ %, [0-9]+ of 17 files above 0.5 %:.* \\| recall 0\\.9[0-9]+: dropout 1\\.000")
# posegraft-repair judged as a user runs it: a held-out clip at another rate with the
# converter's T-pose kept, faults as BVH + STATES.csv, scored against the truth.
if(TARGET posegraft-repair)
  posegraft_test_tool(posegraft-repair-check tools/repair_check.cpp)
  foreach(rate 30 120)
    add_test(NAME repair_check_${rate}hz COMMAND posegraft-repair-check --repair $<TARGET_FILE:posegraft-repair>
      --data ${POSEGRAFT_SAMPLE_DATA_DIR}/cmu --clip 13_26 --rate ${rate} --work ${CMAKE_CURRENT_BINARY_DIR}/repair_check_${rate} --check)
  endforeach()
  # the same through --offline (faults repaired from both sides)
  add_test(NAME repair_check_offline_60hz COMMAND posegraft-repair-check --repair $<TARGET_FILE:posegraft-repair>
    --data ${POSEGRAFT_SAMPLE_DATA_DIR}/cmu --clip 13_26 --rate 60 --work ${CMAKE_CURRENT_BINARY_DIR}/repair_check_offline_60
    --repair-option --offline --check)
endif()
add_test(NAME confidence_sweep_bad_setting COMMAND posegraft-confidence-sweep frozen_s many)
set_tests_properties(confidence_sweep_bad_setting PROPERTIES WILL_FAIL TRUE)

# The pipeline test's pooled-faults figure for any seed base and number of draws (not a
# test: docs/pipeline.md, "How well it repairs"); a one-draw run on the sample clips is.
posegraft_test_tool(posegraft-pipeline-pool tools/pipeline_pool.cpp)
add_test(NAME pipeline_pool_sample COMMAND posegraft-pipeline-pool --seed-base 1 --draws 1)
set_tests_properties(pipeline_pool_sample PROPERTIES
  PASS_REGULAR_EXPRESSION "^seed base 1, 1 draws per clip: faulty frames [1-9][0-9]*, raw [0-9.]+ mm, repaired [0-9.]+ mm \\([0-9.]+ % of raw\\); clean frames [0-9]+, changed [0-9.]+ mm")
add_test(NAME pipeline_pool_by_fault_type COMMAND posegraft-pipeline-pool --seed-base 1 --draws 1 --by-fault-type)
set_tests_properties(pipeline_pool_by_fault_type PROPERTIES
  PASS_REGULAR_EXPRESSION "fold_into_body: faulty frames [1-9][0-9]*, raw [0-9.]+ mm, repaired [0-9.]+ mm \\([0-9.]+ % of raw, [0-9.]+ % of the pool's repaired error\\), corrupted joint-frames detected [01][.][0-9]+; outside the data defects: [0-9]+ frames, [0-9.]+ % of raw; frames with a corrupted joint not detected: [0-9]+, [0-9.]+ % of the type's repaired error\n.*\nseed base 1, 1 draws per clip: ")
add_test(NAME pipeline_pool_bad_option COMMAND posegraft-pipeline-pool --draws none)
set_tests_properties(pipeline_pool_bad_option PROPERTIES WILL_FAIL TRUE)
add_test(NAME pipeline_pool_bad_work_limit COMMAND posegraft-pipeline-pool --search-work-limit -5)
set_tests_properties(pipeline_pool_bad_work_limit PROPERTIES WILL_FAIL TRUE)

# Tests of the command-line tools need the tools built (examples/).
if(TARGET posegraft-test-repair_cli)
  if(TARGET posegraft-repair)
    add_dependencies(posegraft-test-repair_cli posegraft-repair)
    add_dependencies(posegraft-test-gltf_export posegraft-repair)
  else()
    message(STATUS "posegraft: repair_cli test disabled (needs POSEGRAFT_BUILD_EXAMPLES=ON)")
    set_tests_properties(repair_cli gltf_export PROPERTIES DISABLED TRUE)
  endif()
endif()

# --- header hygiene --------------------------------------------------------------
# (1) every public header, and every forwarder of an old path (compat/), compiles alone
#     in its own translation unit;
# (2) two translation units that include the umbrella header link into one
#     program (a missing `inline` is a multiple-definition link error).
set(hygiene_sources)
foreach(root include compat)
  file(GLOB_RECURSE headers CONFIGURE_DEPENDS
    RELATIVE ${PROJECT_SOURCE_DIR}/${root} ${PROJECT_SOURCE_DIR}/${root}/posegraft/*.hpp)
  foreach(header IN LISTS headers)
    string(MAKE_C_IDENTIFIER ${root}/${header} id)
    set(tu ${CMAKE_CURRENT_BINARY_DIR}/hygiene/${id}.cpp)
    file(CONFIGURE OUTPUT ${tu} CONTENT "#include <${header}>\n#include <${header}>\n")
    list(APPEND hygiene_sources ${tu})
  endforeach()
endforeach()
add_library(posegraft_header_hygiene OBJECT ${hygiene_sources})
target_link_libraries(posegraft_header_hygiene PRIVATE posegraft::tools posegraft::flann)
target_compile_options(posegraft_header_hygiene PRIVATE ${POSEGRAFT_TEST_WARNINGS})

add_executable(posegraft-test-odr odr/odr_a.cpp odr/odr_b.cpp $<TARGET_OBJECTS:posegraft_header_hygiene>)
target_link_libraries(posegraft-test-odr PRIVATE posegraft::tools posegraft::flann)
target_compile_options(posegraft-test-odr PRIVATE ${POSEGRAFT_TEST_WARNINGS})
add_test(NAME header_hygiene_odr COMMAND posegraft-test-odr)

# --- the header paths of before 0.2 (compat/, forwarding until 1.0) --------------------
# One translation unit includes every old path and names one thing from each.
add_executable(posegraft-test-compat_old_paths compat/old_paths.cpp)
target_link_libraries(posegraft-test-compat_old_paths PRIVATE posegraft::tools posegraft::flann)
target_compile_options(posegraft-test-compat_old_paths PRIVATE ${POSEGRAFT_TEST_WARNINGS})
add_test(NAME compat_old_paths COMMAND posegraft-test-compat_old_paths)

# --- -fno-exceptions (config.hpp, "Exceptions") ---------------------------------------
# An engine translation unit built without exceptions beside the one that sets posegraft
# up with them; and the runtime headers refusing -fno-exceptions with error.hpp's message.
add_executable(posegraft-test-no_exceptions no_exceptions/engine.cpp no_exceptions/setup.cpp)
target_link_libraries(posegraft-test-no_exceptions PRIVATE posegraft::posegraft)
target_compile_options(posegraft-test-no_exceptions PRIVATE ${POSEGRAFT_TEST_WARNINGS})
target_compile_definitions(posegraft-test-no_exceptions PRIVATE POSEGRAFT_SAMPLE_DATA_DIR="${POSEGRAFT_SAMPLE_DATA_DIR}")
set_source_files_properties(no_exceptions/engine.cpp PROPERTIES COMPILE_OPTIONS -fno-exceptions)
add_test(NAME no_exceptions COMMAND posegraft-test-no_exceptions)
add_library(posegraft_no_exceptions_refused OBJECT EXCLUDE_FROM_ALL no_exceptions/refused.cpp)
target_link_libraries(posegraft_no_exceptions_refused PRIVATE posegraft::posegraft)
target_compile_options(posegraft_no_exceptions_refused PRIVATE -fno-exceptions)
add_test(NAME no_exceptions_refused
  COMMAND ${CMAKE_COMMAND} --build ${PROJECT_BINARY_DIR} --target posegraft_no_exceptions_refused)
set_tests_properties(no_exceptions_refused PROPERTIES PASS_REGULAR_EXPRESSION "posegraft needs C\\+\\+ exceptions")

# --- a separate consumer project against the installed package --------------------
add_test(NAME consumer_find_package
  COMMAND ${CMAKE_COMMAND}
    -DPOSEGRAFT_SOURCE_DIR=${PROJECT_SOURCE_DIR}
    -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer
    -DCMAKE_CXX_COMPILER=${CMAKE_CXX_COMPILER}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer_test.cmake)

# --- the user-facing tools installed next to the headers ----------------------------
if(TARGET posegraft-repair AND TARGET posegraft-eval AND POSEGRAFT_INSTALL)
  add_test(NAME tools_installed
    COMMAND ${CMAKE_COMMAND}
      -DBUILD_DIR=${PROJECT_BINARY_DIR}
      -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/tools_install
      -DVERSION=${PROJECT_VERSION}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_tools_install.cmake)
endif()

# --- the HTML player in a real browser (skipped without Chromium) ---------------------
add_subdirectory(browser)

# --- fuzz targets of the readers; their seed corpora run in every build ---------------
add_subdirectory(fuzz)

# --- the evaluation harness: baseline unit tests and posegraft-eval --quick ------------
add_subdirectory(eval)
