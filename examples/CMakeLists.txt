# Every examples/<name>.cpp becomes the program posegraft-<name> (underscores turn
# into dashes); an example that needs more (OpenNI2...) lives in its own folder
# with its own CMakeLists.txt.
file(GLOB POSEGRAFT_EXAMPLE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src IN LISTS POSEGRAFT_EXAMPLE_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  string(REPLACE "_" "-" exe posegraft-${name})
  add_executable(${exe} ${src})
  target_link_libraries(${exe} PRIVATE posegraft::tools)
  target_compile_options(${exe} PRIVATE -Wall -Wextra)
  target_compile_definitions(${exe} PRIVATE POSEGRAFT_VERSION="${PROJECT_VERSION}")
endforeach()
# The user-facing tools go next to the headers on `cmake --install` (bin/).
if(POSEGRAFT_INSTALL)
  include(GNUInstallDirs)
  install(TARGETS posegraft-repair posegraft-eval RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
file(GLOB POSEGRAFT_EXAMPLE_DIRS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*/CMakeLists.txt)
foreach(cm IN LISTS POSEGRAFT_EXAMPLE_DIRS)
  get_filename_component(dir ${cm} DIRECTORY)
  add_subdirectory(${dir})
endforeach()
