# lessmap::common — geometry, camera model, I/O, and (later) the front end, registration,
# fusion, tiles and metrics shared by the client SDK and the server.
file(GLOB_RECURSE COMMON_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(FILTER COMMON_SOURCES EXCLUDE REGEX "_test\\.cc$")
list(FILTER COMMON_SOURCES EXCLUDE REGEX "_bench\\.cc$")
lessmap_library(common
  SOURCES ${COMMON_SOURCES}
  DEPS Eigen3::Eigen ${OpenCV_LIBS} absl::status absl::statusor absl::strings
       nlohmann_json::nlohmann_json
  PRIVATE_DEPS yaml-cpp zstd::libzstd_shared)
target_include_directories(lessmap_common SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

file(GLOB_RECURSE COMMON_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(test_src ${COMMON_TESTS})
  get_filename_component(test_name ${test_src} NAME_WE)
  lessmap_test(${test_name} SOURCES ${test_src} DEPS lessmap::common)
endforeach()
