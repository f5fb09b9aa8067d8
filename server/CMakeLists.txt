# fabloc_server_lib: the server's pieces (service, facades, registry, dispatcher, persistence, auth,
# metrics), linked by the fabloc-server binary and by the server tests.
find_package(PkgConfig REQUIRED)
pkg_check_modules(FABLOC_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

file(GLOB FABLOC_SERVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
list(FILTER FABLOC_SERVER_SOURCES EXCLUDE REGEX ".*/server_main\\.cc$")

# The dashboard (server/dashboard/), compiled in: FILE=URL path for each asset.
set(FABLOC_DASHBOARD_ASSETS index.html=/ app.js=/dashboard/app.js replay.js=/dashboard/replay.js
  style.css=/dashboard/style.css)
set(FABLOC_DASHBOARD_FILES)
foreach(entry ${FABLOC_DASHBOARD_ASSETS})
  string(REGEX REPLACE "=.*" "" name "${entry}")
  list(APPEND FABLOC_DASHBOARD_FILES ${CMAKE_CURRENT_SOURCE_DIR}/dashboard/${name})
endforeach()
set(FABLOC_DASHBOARD_CC ${CMAKE_CURRENT_BINARY_DIR}/dashboard_assets.cc)
add_custom_command(
  OUTPUT ${FABLOC_DASHBOARD_CC}
  COMMAND ${CMAKE_COMMAND} "-DINPUTS=${FABLOC_DASHBOARD_ASSETS}" -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/dashboard
          -DOUTPUT=${FABLOC_DASHBOARD_CC} -P ${CMAKE_CURRENT_SOURCE_DIR}/dashboard/embed_assets.cmake
  DEPENDS ${FABLOC_DASHBOARD_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/dashboard/embed_assets.cmake
  COMMENT "Embedding the dashboard's assets"
  VERBATIM)

add_library(fabloc_server_lib STATIC ${FABLOC_SERVER_SOURCES} ${FABLOC_DASHBOARD_CC})
target_include_directories(fabloc_server_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fabloc_server_lib
  PUBLIC fabloc_core fabloc_proto gRPC::grpc++ gRPC::grpc++_reflection spdlog::spdlog
         PkgConfig::FABLOC_HTTPLIB nlohmann_json::nlohmann_json OpenSSL::SSL OpenSSL::Crypto
         Threads::Threads
  PRIVATE CLI11::CLI11 absl::synchronization)
# The release this build is (CMake's project version): `fabloc-server --version`, fabloc_build_info.
target_compile_definitions(fabloc_server_lib PRIVATE FABLOC_VERSION="${PROJECT_VERSION}")

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/server_main.cc)
  add_executable(fabloc-server server_main.cc)
  target_link_libraries(fabloc-server PRIVATE fabloc_server_lib CLI11::CLI11)
  target_compile_definitions(fabloc-server PRIVATE
    FABLOC_BUNDLED_DATA="${PROJECT_SOURCE_DIR}/data/ujiindoorloc-training.csv.gz")
  install(TARGETS fabloc-server RUNTIME DESTINATION bin)
endif()
