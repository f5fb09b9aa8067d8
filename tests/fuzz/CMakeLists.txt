# The libFuzzer targets: the UJIIndoorLoc CSV loader, the model-file loader, the track token reader and the HTTP request
# decoding (server/http_request_decoding.h: JSON, CSV and query parameters into service input). Seed corpora live in corpus/<target>/, inputs that once crashed in
# regressions/<target>/.
#
# With FABLOC_BUILD_FUZZERS=ON (clang; the top-level CMakeLists instruments every library with
# -fsanitize=fuzzer-no-link plus ASan/UBSan) each target links libFuzzer; tools/fuzz.sh runs them.
# Otherwise each target is built with replay_main.cc instead and ctest replays the seed corpus and
# every regression input through it, so a fixed crash stays fixed in the ordinary suite.
set(FABLOC_FUZZ_TARGETS fuzz_csv fuzz_model_file fuzz_http_request_decoding fuzz_track_token)
set(fuzz_csv_LIBS fabloc_core)
set(fuzz_model_file_LIBS fabloc_core ZLIB::ZLIB)
set(fuzz_http_request_decoding_LIBS fabloc_server_lib)
set(fuzz_track_token_LIBS fabloc_core)

foreach(target IN LISTS FABLOC_FUZZ_TARGETS)
  if(FABLOC_BUILD_FUZZERS)
    add_executable(${target} ${target}.cc)
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(${target} ${target}.cc replay_main.cc)
    add_test(NAME ${target}_replay
             COMMAND ${target} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${target}
                     ${CMAKE_CURRENT_SOURCE_DIR}/regressions/${target})
    math(EXPR replay_timeout "300 * ${FABLOC_TEST_TIMEOUT_SCALE}")
    set_tests_properties(${target}_replay PROPERTIES TIMEOUT ${replay_timeout})
  endif()
  target_include_directories(${target} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(${target} PRIVATE ${${target}_LIBS})
endforeach()

# Writes the small seed models of corpus/fuzz_model_file/ (see write_model_seeds.cc); not a test.
if(NOT FABLOC_BUILD_FUZZERS)
  add_executable(write_model_seeds write_model_seeds.cc)
  target_include_directories(write_model_seeds PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_libraries(write_model_seeds PRIVATE fabloc_core)
endif()
