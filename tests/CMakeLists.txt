# GoogleTest suites, one executable per source folder they mirror. Integration tests start the real
# binaries (paths passed in as compile definitions) on loopback with ephemeral ports.
include(GoogleTest)

# ThreadSanitizer runs the code 5 to 15 times slower, and two cores run the whole suite: its tests
# get four times their usual time limit (the limits stop a hung test, they measure nothing).
set(FABLOC_TEST_TIMEOUT_SCALE 1)
if(FABLOC_SANITIZE MATCHES "thread")
  set(FABLOC_TEST_TIMEOUT_SCALE 4)
endif()
math(EXPR FABLOC_UNIT_TEST_TIMEOUT "600 * ${FABLOC_TEST_TIMEOUT_SCALE}")
math(EXPR FABLOC_INTEGRATION_TEST_TIMEOUT "900 * ${FABLOC_TEST_TIMEOUT_SCALE}")

# Under a sanitizer the suites' own code compiles at -O1: a test file's compile there is mostly
# code generation for GoogleTest's macros under ASan and UBSan, and takes about 0.6x as long at -O1
# as at -O2 (core_tests whole, with its link, 0.78x). The code under test, the libraries and the
# binaries the integration tests start, keeps the build's -O2.
set(FABLOC_TEST_COMPILE_OPTIONS "")
if(FABLOC_SANITIZE)
  set(FABLOC_TEST_COMPILE_OPTIONS -O1)
endif()

set(FABLOC_TEST_DEFS
  FABLOC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  FABLOC_BINARY_DIR="${CMAKE_BINARY_DIR}")

file(GLOB FABLOC_CORE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/core/*_test.cc)
if(FABLOC_CORE_TESTS)
  add_executable(core_tests ${FABLOC_CORE_TESTS})
  target_link_libraries(core_tests PRIVATE fabloc_core GTest::gtest_main GTest::gmock)
  target_compile_options(core_tests PRIVATE ${FABLOC_TEST_COMPILE_OPTIONS})
  target_compile_definitions(core_tests PRIVATE ${FABLOC_TEST_DEFS})
  gtest_discover_tests(core_tests DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT ${FABLOC_UNIT_TEST_TIMEOUT})
endif()

file(GLOB FABLOC_SERVER_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/server/*_test.cc)
if(FABLOC_SERVER_TESTS AND TARGET fabloc-server)
  add_executable(server_tests ${FABLOC_SERVER_TESTS} ${CMAKE_CURRENT_SOURCE_DIR}/testing/server_process.cc)
  target_link_libraries(server_tests PRIVATE fabloc_server_lib fabloc_client GTest::gtest_main GTest::gmock)
  target_compile_options(server_tests PRIVATE ${FABLOC_TEST_COMPILE_OPTIONS})
  target_compile_definitions(server_tests PRIVATE ${FABLOC_TEST_DEFS}
    FABLOC_SERVER_BIN="$<TARGET_FILE:fabloc-server>" FABLOC_CLI_BIN="$<TARGET_FILE:fabloc>")
  add_dependencies(server_tests fabloc-server fabloc)
  gtest_discover_tests(server_tests DISCOVERY_TIMEOUT 120 PROPERTIES TIMEOUT ${FABLOC_INTEGRATION_TEST_TIMEOUT} RUN_SERIAL TRUE)
endif()

file(GLOB FABLOC_CLIENT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/client/*_test.cc)
if(FABLOC_CLIENT_TESTS AND TARGET fabloc-server)
  add_executable(client_tests ${FABLOC_CLIENT_TESTS} ${CMAKE_CURRENT_SOURCE_DIR}/testing/server_process.cc)
  target_link_libraries(client_tests PRIVATE fabloc_client GTest::gtest_main GTest::gmock)
  target_compile_options(client_tests PRIVATE ${FABLOC_TEST_COMPILE_OPTIONS})
  target_compile_definitions(client_tests PRIVATE ${FABLOC_TEST_DEFS}
    FABLOC_SERVER_BIN="$<TARGET_FILE:fabloc-server>" FABLOC_CLI_BIN="$<TARGET_FILE:fabloc>")
  add_dependencies(client_tests fabloc-server fabloc)
  # The eval tests run `fabloc eval` alone (no server, no port, no deadline), the longest tests of
  # the suite: they run beside others. The rest start servers and time requests: one at a time.
  set(FABLOC_CLIENT_PARALLEL_TESTS "EvalCommandTest.*:EvalReportTest.*")
  gtest_discover_tests(client_tests DISCOVERY_TIMEOUT 120 TEST_FILTER "${FABLOC_CLIENT_PARALLEL_TESTS}"
    PROPERTIES TIMEOUT ${FABLOC_INTEGRATION_TEST_TIMEOUT})
  gtest_discover_tests(client_tests DISCOVERY_TIMEOUT 120 TEST_FILTER "-${FABLOC_CLIENT_PARALLEL_TESTS}"
    PROPERTIES TIMEOUT ${FABLOC_INTEGRATION_TEST_TIMEOUT} RUN_SERIAL TRUE)
endif()

# The dashboard and the eval report in headless Chromium (tests/browser/); screenshots go to
# build/test-artifacts/. tools/install-deps.sh installs node and chromium.
if(TARGET fabloc-server AND TARGET split_by_user)
  find_program(FABLOC_NODE node REQUIRED)
  add_test(NAME browser.dashboard_and_report
    COMMAND ${FABLOC_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/browser/dashboard_browser_test.mjs
      --server $<TARGET_FILE:fabloc-server> --cli $<TARGET_FILE:fabloc> --split $<TARGET_FILE:split_by_user>
      --source ${PROJECT_SOURCE_DIR} --artifacts ${CMAKE_BINARY_DIR}/test-artifacts)
  set_tests_properties(browser.dashboard_and_report PROPERTIES TIMEOUT ${FABLOC_UNIT_TEST_TIMEOUT} RUN_SERIAL TRUE)
endif()

# Ordinary builds replay the fuzz corpora and regression inputs (tests/fuzz/CMakeLists.txt).
if(NOT FABLOC_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
