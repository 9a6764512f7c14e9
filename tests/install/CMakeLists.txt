# tests/install: installs the SDK into a temporary prefix and builds a tiny outside project
# against it with find_package(lessmap) (tests/install/consumer).
find_program(LESSMAP_CCACHE ccache)
add_test(NAME install_find_package
  COMMAND ${CMAKE_COMMAND}
    -DBUILD_DIR=${CMAKE_BINARY_DIR}
    -DPREFIX=${CMAKE_CURRENT_BINARY_DIR}/prefix
    -DCONSUMER_SRC=${CMAKE_CURRENT_SOURCE_DIR}/consumer
    -DCONSUMER_BUILD=${CMAKE_CURRENT_BINARY_DIR}/consumer-build
    -DGENERATOR=${CMAKE_GENERATOR}
    -DCOMPILER=${CMAKE_CXX_COMPILER}
    -DLAUNCHER=${LESSMAP_CCACHE}
    -P ${CMAKE_CURRENT_SOURCE_DIR}/run_install_test.cmake)
set_tests_properties(install_find_package PROPERTIES TIMEOUT 300 LABELS install)
