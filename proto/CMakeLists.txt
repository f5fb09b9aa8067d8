# fabloc_proto: C++ code generated from proto/fabloc/v1/localizer.proto (messages and gRPC stubs).
set(FABLOC_PROTO ${CMAKE_CURRENT_SOURCE_DIR}/fabloc/v1/localizer.proto)
set(FABLOC_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${FABLOC_PROTO_OUT})
set(FABLOC_PROTO_SRCS
  ${FABLOC_PROTO_OUT}/fabloc/v1/localizer.pb.cc
  ${FABLOC_PROTO_OUT}/fabloc/v1/localizer.grpc.pb.cc)
set(FABLOC_PROTO_HDRS
  ${FABLOC_PROTO_OUT}/fabloc/v1/localizer.pb.h
  ${FABLOC_PROTO_OUT}/fabloc/v1/localizer.grpc.pb.h)
find_program(GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
add_custom_command(
  OUTPUT ${FABLOC_PROTO_SRCS} ${FABLOC_PROTO_HDRS}
  COMMAND protobuf::protoc
    --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
    --cpp_out=${FABLOC_PROTO_OUT}
    --grpc_out=${FABLOC_PROTO_OUT}
    --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN}
    ${FABLOC_PROTO}
  DEPENDS ${FABLOC_PROTO}
  COMMENT "Generating C++ from localizer.proto")
add_library(fabloc_proto STATIC ${FABLOC_PROTO_SRCS})
target_include_directories(fabloc_proto PUBLIC ${FABLOC_PROTO_OUT})
target_link_libraries(fabloc_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
target_compile_options(fabloc_proto PRIVATE -w)
