# tests/sim: the world and sensor simulator (lessmap::sim) and the lessmap-sim binary.
# Sources are globbed so the simulator's parts can grow without editing this file:
#   *.cc           -> lessmap::sim library
#   *_test.cc      -> one GoogleTest binary each
#   *_bench.cc     -> one Google Benchmark binary each (in build/bin)
#   sim_main.cc    -> lessmap-sim
file(GLOB SIM_ALL CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
set(SIM_SOURCES ${SIM_ALL})
list(FILTER SIM_SOURCES EXCLUDE REGEX "(_test|_bench|_main)\\.cc$")
if(SIM_SOURCES)
  lessmap_library(sim SOURCES ${SIM_SOURCES} DEPS lessmap::common PRIVATE_DEPS yaml-cpp)
else()
  add_library(lessmap_sim INTERFACE)
  add_library(lessmap::sim ALIAS lessmap_sim)
  target_link_libraries(lessmap_sim INTERFACE lessmap::common)
endif()

file(GLOB SIM_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cc)
foreach(src ${SIM_TESTS})
  get_filename_component(name ${src} NAME_WE)
  lessmap_test(sim_${name} SOURCES ${src} DEPS lessmap::sim)
endforeach()

file(GLOB SIM_BENCHES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_bench.cc)
foreach(src ${SIM_BENCHES})
  get_filename_component(name ${src} NAME_WE)
  lessmap_executable(${name} SOURCES ${src} DEPS lessmap::sim benchmark::benchmark)
endforeach()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/sim_main.cc)
  lessmap_executable(lessmap-sim SOURCES sim_main.cc DEPS lessmap::sim CLI11::CLI11)
endif()
