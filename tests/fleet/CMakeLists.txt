# tests/fleet: the multi-vehicle driver. lessmap::fleet (fleet.cc + the map PNG renderer of
# the `lessmap` tool), the lessmap-fleet binary and a quick fleet test against a real server.
if(NOT TARGET lessmap_sdk OR NOT TARGET lessmap_sim)
  return()
endif()
lessmap_library(fleet SOURCES fleet.cc ${PROJECT_SOURCE_DIR}/client_sdk/tools/map_render.cc
  DEPS lessmap::sdk lessmap::sim lessmap::proto)
lessmap_executable(lessmap-fleet SOURCES fleet_main.cc DEPS lessmap::fleet CLI11::CLI11)
if(TARGET lessmap-server AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/fleet_test.cc)
  lessmap_test(fleet_test SOURCES fleet_test.cc DEPS lessmap::fleet LABELS integration TIMEOUT 180)
  add_dependencies(fleet_test lessmap-server)
endif()
