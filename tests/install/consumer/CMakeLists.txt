# An outside project using the installed SDK.
cmake_minimum_required(VERSION 3.22)
project(lessmap_consumer LANGUAGES CXX)
find_package(lessmap 0.1 REQUIRED)
message(STATUS "lessmap_DIR=${lessmap_DIR}")
add_executable(consumer main.cc)
target_link_libraries(consumer PRIVATE lessmap::sdk)
