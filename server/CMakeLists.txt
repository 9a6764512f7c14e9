# server/: the map server (DESIGN.md section 13). lessmap::server holds the tile store, merge
# engine, auth and gRPC services; the binaries are thin mains over it.
find_package(gRPC CONFIG REQUIRED)

file(GLOB_RECURSE SERVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(FILTER SERVER_SOURCES EXCLUDE REGEX "(_test|_main)\\.cc$")
lessmap_library(server
  SOURCES ${SERVER_SOURCES}
  DEPS lessmap::common lessmap::proto gRPC::grpc++ absl::status absl::statusor
  PRIVATE_DEPS SQLite::SQLite3 OpenSSL::Crypto gRPC::grpc++_reflection yaml-cpp
               zstd::libzstd_shared)

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/server_main.cc)
  lessmap_executable(lessmap-server SOURCES server_main.cc
    DEPS lessmap::server CLI11::CLI11 gRPC::grpc++_reflection)
endif()
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/admin_main.cc)
  lessmap_executable(lessmap-admin SOURCES admin_main.cc
    DEPS lessmap::server CLI11::CLI11 nlohmann_json::nlohmann_json)
endif()

file(GLOB_RECURSE SERVER_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(src ${SERVER_TESTS})
  get_filename_component(name ${src} NAME_WE)
  lessmap_test(server_${name} SOURCES ${src} DEPS lessmap::server SQLite::SQLite3)
endforeach()
