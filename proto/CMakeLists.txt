# lessmap::proto — the generated lessmap.v1 messages and gRPC stubs that client SDK, server
# and tools all link. Generated code is compiled without -Werror.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)

file(GLOB PROTO_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lessmap/v1/*.proto)
set(PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${PROTO_OUT})
set(PROTO_SRCS)
foreach(proto ${PROTO_FILES})
  get_filename_component(name ${proto} NAME_WE)
  set(base ${PROTO_OUT}/lessmap/v1/${name})
  add_custom_command(
    OUTPUT ${base}.pb.cc ${base}.pb.h ${base}.grpc.pb.cc ${base}.grpc.pb.h
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${PROTO_OUT} --grpc_out=${PROTO_OUT}
      --plugin=protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
      ${proto}
    DEPENDS ${proto} ${PROTO_FILES}
    COMMENT "protoc ${name}.proto")
  list(APPEND PROTO_SRCS ${base}.pb.cc ${base}.grpc.pb.cc)
endforeach()

add_library(lessmap_proto ${PROTO_SRCS})
add_library(lessmap::proto ALIAS lessmap_proto)
target_compile_features(lessmap_proto PUBLIC cxx_std_17)
target_include_directories(lessmap_proto SYSTEM PUBLIC $<BUILD_INTERFACE:${PROTO_OUT}>)
target_link_libraries(lessmap_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
