# client_sdk: what a vehicle runs (lessmap::sdk) and the `lessmap` command-line tool.
#   client_sdk/**/*.cc outside tools/  -> lessmap::sdk
#   client_sdk/**/*_test.cc            -> one GoogleTest binary each
#   client_sdk/tools/*.cc              -> the `lessmap` executable: one file per subcommand,
#                                         tools/cmd_<name>.cc, dispatched from tools/lessmap_main.cc
file(GLOB_RECURSE SDK_ALL CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
set(SDK_SOURCES ${SDK_ALL})
list(FILTER SDK_SOURCES EXCLUDE REGEX "(_test|_bench|_main)\\.cc$")
list(FILTER SDK_SOURCES EXCLUDE REGEX "/tools/")
lessmap_library(sdk SOURCES ${SDK_SOURCES} DEPS lessmap::common Ceres::ceres)

set(SDK_TESTS ${SDK_ALL})
list(FILTER SDK_TESTS INCLUDE REGEX "_test\\.cc$")
foreach(src ${SDK_TESTS})
  get_filename_component(name ${src} NAME_WE)
  lessmap_test(${name} SOURCES ${src} DEPS lessmap::sdk)
endforeach()

file(GLOB LESSMAP_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/*.cc)
list(FILTER LESSMAP_CLI_SOURCES EXCLUDE REGEX "_test\\.cc$")
if(LESSMAP_CLI_SOURCES)
  lessmap_executable(lessmap SOURCES ${LESSMAP_CLI_SOURCES} DEPS lessmap::sdk lessmap::common CLI11::CLI11)
endif()
