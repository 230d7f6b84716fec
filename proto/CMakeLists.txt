# proto/: the wire API. hvs_proto = the generated C++ messages and gRPC stubs; hvs_proto_python = the Python
# modules (messages + stubs) in ${PROJECT_BINARY_DIR}/python for the Python client (clients/python/).
set(HVS_PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/hvs/v1/messages.proto ${CMAKE_CURRENT_SOURCE_DIR}/hvs/v1/verifier.proto)

add_library(hvs_proto_messages STATIC ${CMAKE_CURRENT_SOURCE_DIR}/hvs/v1/messages.proto)
protobuf_generate(TARGET hvs_proto_messages IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
  PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
target_include_directories(hvs_proto_messages PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(hvs_proto_messages PUBLIC protobuf::libprotobuf)
add_library(hvs::proto_messages ALIAS hvs_proto_messages)

if(NOT HVS_FUZZ)
  add_library(hvs_proto STATIC ${CMAKE_CURRENT_SOURCE_DIR}/hvs/v1/verifier.proto)
  protobuf_generate(TARGET hvs_proto IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
    PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR})
  protobuf_generate(TARGET hvs_proto LANGUAGE grpc IMPORT_DIRS ${CMAKE_CURRENT_SOURCE_DIR}
    PROTOC_OUT_DIR ${CMAKE_CURRENT_BINARY_DIR}
    PLUGIN protoc-gen-grpc=$<TARGET_FILE:gRPC::grpc_cpp_plugin>
    GENERATE_EXTENSIONS .grpc.pb.h .grpc.pb.cc)
  target_include_directories(hvs_proto PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
  target_link_libraries(hvs_proto PUBLIC hvs_proto_messages gRPC::grpc++)
  add_library(hvs::proto ALIAS hvs_proto)

  # Python: protoc's python and grpc_python generators (Debian's python3-grpcio, python3-protobuf).
  find_program(GRPC_PYTHON_PLUGIN grpc_python_plugin REQUIRED)
  set(PY_OUT ${PROJECT_BINARY_DIR}/python)
  # Also grpc.health.v1 and grpc.reflection.v1alpha from Debian's grpc-proto (python3-grpcio lacks them).
  set(GRPC_PROTO_DIR /usr/share/grpc-proto)
  set(GRPC_STD_PROTOS ${GRPC_PROTO_DIR}/grpc/health/v1/health.proto
                      ${GRPC_PROTO_DIR}/grpc/reflection/v1alpha/reflection.proto)
  set(PY_FILES ${PY_OUT}/hvs/v1/messages_pb2.py ${PY_OUT}/hvs/v1/verifier_pb2.py ${PY_OUT}/hvs/v1/verifier_pb2_grpc.py
               ${PY_OUT}/grpc_std/grpc/health/v1/health_pb2_grpc.py)
  add_custom_command(OUTPUT ${PY_FILES}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${PY_OUT}/grpc_std
    COMMAND protobuf::protoc -I ${CMAKE_CURRENT_SOURCE_DIR} --python_out=${PY_OUT} --grpc_python_out=${PY_OUT}
            --plugin=protoc-gen-grpc_python=${GRPC_PYTHON_PLUGIN} ${HVS_PROTOS}
    COMMAND protobuf::protoc -I ${GRPC_PROTO_DIR} --python_out=${PY_OUT}/grpc_std --grpc_python_out=${PY_OUT}/grpc_std
            --plugin=protoc-gen-grpc_python=${GRPC_PYTHON_PLUGIN} ${GRPC_STD_PROTOS}
    COMMAND ${CMAKE_COMMAND} -E touch ${PY_OUT}/hvs/__init__.py ${PY_OUT}/hvs/v1/__init__.py
    DEPENDS ${HVS_PROTOS} COMMENT "Python stubs for proto/hvs/v1 and grpc health/reflection")
  add_custom_target(hvs_proto_python ALL DEPENDS ${PY_FILES})
endif()
