# The HTML player in a real browser: headless Chromium opens pages written by
# tools/html_player.hpp and the test reads back the DOM and screenshots. Without a
# Chromium the test exits 77 and ctest reports it as skipped; CI installs Debian's
# chromium (apt-get install -y chromium).
add_executable(posegraft-test-browser-player test_browser_player.cpp)
target_link_libraries(posegraft-test-browser-player PRIVATE Catch2::Catch2 posegraft::tools)
target_compile_options(posegraft-test-browser-player PRIVATE ${POSEGRAFT_TEST_WARNINGS})
target_compile_definitions(posegraft-test-browser-player PRIVATE
  POSEGRAFT_SAMPLE_DATA_DIR="${POSEGRAFT_SAMPLE_DATA_DIR}"
  POSEGRAFT_BROWSER_OUT_DIR="${CMAKE_CURRENT_BINARY_DIR}/out")
add_test(NAME browser_player COMMAND posegraft-test-browser-player)
set_tests_properties(browser_player PROPERTIES
  SKIP_RETURN_CODE 77
  TIMEOUT 600
  WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
