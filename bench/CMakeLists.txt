# Every bench/<name>.cpp becomes the program posegraft-bench-<name>. Benchmarks
# print figures; they never assert a wall-clock limit.
file(GLOB POSEGRAFT_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src IN LISTS POSEGRAFT_BENCH_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  string(REPLACE "_" "-" exe posegraft-bench-${name})
  add_executable(${exe} ${src})
  target_link_libraries(${exe} PRIVATE posegraft::tools posegraft::flann)
  target_compile_options(${exe} PRIVATE -Wall -Wextra)
  target_compile_definitions(${exe} PRIVATE
    POSEGRAFT_SAMPLE_DATA_DIR="${POSEGRAFT_SAMPLE_DATA_DIR}"
    POSEGRAFT_SHARED_DATA_DIR="${POSEGRAFT_SHARED_DATA_DIR}")
endforeach()

# The benchmark's relied-upon command line and JSON lines, checked on the sample clips:
# a subset of the real samples and a database scaled beyond them (synthetic clips).
if(POSEGRAFT_BUILD_TESTS)
  foreach(poses 3000 12000)
    add_test(NAME bench_search_contract_${poses}
      COMMAND ${CMAKE_COMMAND} -DBENCH=$<TARGET_FILE:posegraft-bench-search> -DDATA=${POSEGRAFT_SAMPLE_DATA_DIR}/cmu
              -DPOSES=${poses} -DQUERIES=30 -P ${CMAKE_CURRENT_SOURCE_DIR}/contract_search.cmake)
  endforeach()
endif()
