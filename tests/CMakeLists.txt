find_package(GTest REQUIRED)
include(GoogleTest)

# hvs_add_test(NAME SOURCES ... LIBS ...): one GoogleTest executable registered with CTest.
function(hvs_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} hvs::warnings GTest::gtest GTest::gtest_main Threads::Threads)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(${name} PRIVATE
    HVS_SHARED_DATA="${HVS_SHARED_DATA}" HVS_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    HVS_BINARY_DIR="${PROJECT_BINARY_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "HVS_VK_VALIDATION=1")
endfunction()

include(${CMAKE_CURRENT_SOURCE_DIR}/core_tests.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/render_tests.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/verify_tests.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/match_tests.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/pipeline_tests.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/app_tests.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/server_tests.cmake)
