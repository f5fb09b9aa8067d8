# fabloc_client: the C++ client library (gRPC and HTTP) and the `fabloc` command line built on it.
#
# Debian's cpp-httplib is compiled (libcpp-httplib.so) with OpenSSL, zlib and brotli support; its
# pkg-config file carries the matching CPPHTTPLIB_* defines, which every user must compile with so
# that the class layouts agree with the library's.
find_package(PkgConfig REQUIRED)
pkg_check_modules(FABLOC_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

add_library(fabloc_client STATIC
  client.cc
  grpc_client.cc
  http_client.cc
  proto_convert.cc
  remote_status.cc)
target_include_directories(fabloc_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fabloc_client
  PUBLIC fabloc_core fabloc_proto gRPC::grpc++
  PRIVATE PkgConfig::FABLOC_HTTPLIB nlohmann_json::nlohmann_json OpenSSL::SSL OpenSSL::Crypto)

# One file per subcommand: eval_command.cc, localize_command.cc, train_command.cc, ...
file(GLOB FABLOC_CLI_COMMANDS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_command.cc)
add_executable(fabloc
  main.cc
  ${FABLOC_CLI_COMMANDS}
  cli_context.cc
  eval_report.cc
  svg_canvas.cc
  load_generator.cc
  latency_recorder.cc
  progress_bar.cc
  track_eval.cc)
target_link_libraries(fabloc PRIVATE fabloc_client fabloc_core CLI11::CLI11 PkgConfig::FABLOC_HTTPLIB
  nlohmann_json::nlohmann_json Threads::Threads)
target_compile_definitions(fabloc PRIVATE
  FABLOC_BUNDLED_DATA="${PROJECT_SOURCE_DIR}/data/ujiindoorloc-training.csv.gz")
install(TARGETS fabloc RUNTIME DESTINATION bin)
