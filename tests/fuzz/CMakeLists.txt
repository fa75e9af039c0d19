# Fuzz targets of posegraft's readers (docs/reliability.md).
#
# Always built: posegraft-fuzz-regress-<target>, the target's check function run on
# every file of its seed corpus (corpus/<target>/) without libFuzzer; ctest
# fuzz_corpus_<target>. Every allocation there is capped (corpus_main.cpp), so an
# input that would make a reader allocate an absurd size fails the test.
#
# With -DPOSEGRAFT_BUILD_FUZZERS=ON and clang: posegraft-fuzz-<target>, the libFuzzer
# binaries (-fsanitize=fuzzer,address,undefined), and ctest fuzz_<target>, a short
# fuzzing run of POSEGRAFT_FUZZ_SECONDS seconds per target from the seed corpus
# (new inputs go to the build folder, never into the source tree).
option(POSEGRAFT_BUILD_FUZZERS "Build the libFuzzer targets of the readers (clang only)" OFF)
set(POSEGRAFT_FUZZ_SECONDS 30 CACHE STRING "Seconds each fuzz_<target> ctest entry fuzzes")
set(POSEGRAFT_FUZZ_MALLOC_LIMIT_MB 64 CACHE STRING "Largest single allocation (MB) a fuzz input may cause")

set(POSEGRAFT_FUZZ_TARGETS bvh stream_csv kinect2_csv limit_table pose_database states_csv rig_map)

foreach(target IN LISTS POSEGRAFT_FUZZ_TARGETS)
  add_executable(posegraft-fuzz-regress-${target} fuzz_${target}.cpp corpus_main.cpp)
  target_link_libraries(posegraft-fuzz-regress-${target} PRIVATE posegraft::tools)
  target_compile_options(posegraft-fuzz-regress-${target} PRIVATE ${POSEGRAFT_TEST_WARNINGS})
  target_compile_definitions(posegraft-fuzz-regress-${target} PRIVATE
    POSEGRAFT_SAMPLE_DATA_DIR="${POSEGRAFT_SAMPLE_DATA_DIR}"
    POSEGRAFT_FUZZ_MALLOC_LIMIT_MB=${POSEGRAFT_FUZZ_MALLOC_LIMIT_MB})
  add_test(NAME fuzz_corpus_${target}
    COMMAND posegraft-fuzz-regress-${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
endforeach()

# Writes the generated seeds (see make_seeds.cpp); built only on request.
add_executable(posegraft-fuzz-make-seeds EXCLUDE_FROM_ALL make_seeds.cpp)
target_link_libraries(posegraft-fuzz-make-seeds PRIVATE posegraft::tools)
target_compile_options(posegraft-fuzz-make-seeds PRIVATE ${POSEGRAFT_TEST_WARNINGS})
target_compile_definitions(posegraft-fuzz-make-seeds PRIVATE POSEGRAFT_SAMPLE_DATA_DIR="${POSEGRAFT_SAMPLE_DATA_DIR}")

if(POSEGRAFT_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(WARNING "posegraft: POSEGRAFT_BUILD_FUZZERS needs clang (libFuzzer); "
                    "${CMAKE_CXX_COMPILER_ID} found, fuzz targets not built")
  else()
    set(fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g)
    foreach(target IN LISTS POSEGRAFT_FUZZ_TARGETS)
      add_executable(posegraft-fuzz-${target} fuzz_${target}.cpp)
      target_link_libraries(posegraft-fuzz-${target} PRIVATE posegraft::tools)
      target_compile_options(posegraft-fuzz-${target} PRIVATE ${POSEGRAFT_TEST_WARNINGS} ${fuzz_flags})
      target_link_options(posegraft-fuzz-${target} PRIVATE ${fuzz_flags})
      target_compile_definitions(posegraft-fuzz-${target} PRIVATE POSEGRAFT_SAMPLE_DATA_DIR="${POSEGRAFT_SAMPLE_DATA_DIR}")
      set(work ${CMAKE_CURRENT_BINARY_DIR}/fuzz-work/${target})
      file(MAKE_DIRECTORY ${work}/corpus ${work}/artifacts)
      # The first corpus folder receives new inputs; the seeds are only read.
      add_test(NAME fuzz_${target}
        COMMAND posegraft-fuzz-${target}
          -max_total_time=${POSEGRAFT_FUZZ_SECONDS}
          -malloc_limit_mb=${POSEGRAFT_FUZZ_MALLOC_LIMIT_MB} -rss_limit_mb=2048 -timeout=20
          -print_final_stats=1 -artifact_prefix=${work}/artifacts/
          ${work}/corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target})
      set_tests_properties(fuzz_${target} PROPERTIES
        TIMEOUT 600
        ENVIRONMENT "UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1")
    endforeach()
  endif()
endif()
