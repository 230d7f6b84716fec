# The network service: HTTP/metrics (no gRPC) and the gRPC server end to end.
hvs_add_test(test_http_metrics SOURCES server/test_http_metrics.cpp LIBS hvs::http)
hvs_add_test(test_convert SOURCES server/test_convert.cpp LIBS GTest::gmock hvs::convert)
# Real `hvs serve` processes on loopback ports (they are started and stopped by the tests themselves).
hvs_add_test(test_service SOURCES server/test_service.cpp server/test_service_ops.cpp server/test_service_recognize.cpp
  LIBS GTest::gmock hvs::server)
add_dependencies(test_service hvs)
target_compile_definitions(test_service PRIVATE HVS_CLI="$<TARGET_FILE:hvs>")
set_tests_properties(${test_service_TESTS} PROPERTIES RUN_SERIAL TRUE)
# The Python client (clients/python) against real servers: Debian's python3-grpcio, stubs from proto/.
add_test(NAME test_python_client COMMAND ${CMAKE_COMMAND} -E env
  HVS_CLI=$<TARGET_FILE:hvs> HVS_PYTHON_STUBS=${PROJECT_BINARY_DIR}/python
  HVS_SHARED_DATA=${HVS_SHARED_DATA} HVS_SOURCE_DIR=${PROJECT_SOURCE_DIR} HVS_VK_VALIDATION=1
  /usr/bin/python3 ${PROJECT_SOURCE_DIR}/tests/server/test_python_client.py)
set_tests_properties(test_python_client PROPERTIES TIMEOUT 180 RUN_SERIAL TRUE)
# The web view over HTTP, and the page in headless Chromium (puppeteer-core from scripts/setup.sh).
add_executable(scan_once server/scan_once.cpp)
target_include_directories(scan_once PRIVATE ${PROJECT_SOURCE_DIR})
target_link_libraries(scan_once PRIVATE hvs::server)
hvs_add_test(test_web SOURCES server/test_web.cpp LIBS GTest::gmock hvs::server)
add_dependencies(test_web hvs scan_once)
target_compile_definitions(test_web PRIVATE HVS_CLI="$<TARGET_FILE:hvs>" HVS_BROWSER_SCAN_TOOL="$<TARGET_FILE:scan_once>")
# Faults and a short soak of the server (HARDENING.md "Server").
hvs_add_test(test_faults SOURCES server/test_faults.cpp LIBS GTest::gmock hvs::server)
add_dependencies(test_faults hvs)
target_compile_definitions(test_faults PRIVATE HVS_CLI="$<TARGET_FILE:hvs>")
# The capture sites' work queue against real nats-server processes on loopback ports (issue 20).
hvs_add_test(test_job_queue SOURCES server/test_job_queue.cpp LIBS GTest::gmock hvs::queue hvs::convert)
set_tests_properties(${test_job_queue_TESTS} PROPERTIES RUN_SERIAL TRUE)
# `hvs worker` and `hvs site` processes against real nats-server processes on hv_synthetic_dev (issue 20).
hvs_add_test(test_queue_cli SOURCES server/test_queue_cli.cpp LIBS GTest::gmock hvs::queue hvs::proto_messages)
add_dependencies(test_queue_cli hvs)
target_compile_definitions(test_queue_cli PRIVATE HVS_CLI="$<TARGET_FILE:hvs>")
set_tests_properties(${test_queue_cli_TESTS} PROPERTIES RUN_SERIAL TRUE)
