# client_sdk: what a vehicle runs (lessmap::sdk) and the `lessmap` command-line tool.
#   client_sdk/**/*.cc outside tools/  -> lessmap::sdk
#   client_sdk/**/*_test.cc            -> one GoogleTest binary each
#   client_sdk/tools/*.cc              -> the `lessmap` executable: one file per subcommand,
#                                         tools/cmd_<name>.cc, dispatched from tools/lessmap_main.cc
file(GLOB_RECURSE SDK_ALL CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
set(SDK_SOURCES ${SDK_ALL})
list(FILTER SDK_SOURCES EXCLUDE REGEX "(_test|_bench|_main)\\.cc$")
list(FILTER SDK_SOURCES EXCLUDE REGEX "/tools/")
find_package(gRPC CONFIG REQUIRED)
lessmap_library(sdk SOURCES ${SDK_SOURCES} DEPS lessmap::common lessmap::proto Ceres::ceres gRPC::grpc++)
# The public facade's headers: #include "lessmap/session.h".
target_include_directories(lessmap_sdk PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include> $<INSTALL_INTERFACE:include>)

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

# Installable SDK (DESIGN.md section 14): `cmake --install build --prefix P [--component sdk]`
# gives P/include/lessmap/session.h, the static libraries and a package config, so another
# project does find_package(lessmap) and target_link_libraries(app lessmap::sdk).
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
set(LESSMAP_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/lessmap)
set_target_properties(lessmap_sdk PROPERTIES EXPORT_NAME sdk)
set_target_properties(lessmap_common PROPERTIES EXPORT_NAME common)
set_target_properties(lessmap_proto PROPERTIES EXPORT_NAME proto)
install(TARGETS lessmap_sdk lessmap_common lessmap_proto EXPORT lessmapTargets
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT sdk
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT sdk
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
# The public header needs no internal header.
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/lessmap
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT sdk FILES_MATCHING PATTERN "*.h")
install(EXPORT lessmapTargets NAMESPACE lessmap:: DESTINATION ${LESSMAP_CMAKE_DIR} COMPONENT sdk)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/lessmapConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/lessmapConfig.cmake INSTALL_DESTINATION ${LESSMAP_CMAKE_DIR})
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/lessmapConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/lessmapConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/lessmapConfigVersion.cmake
  DESTINATION ${LESSMAP_CMAKE_DIR} COMPONENT sdk)
