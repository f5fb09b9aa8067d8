# fabloc_core: the FAB-MAP engine as a library. No networking and no protobuf here (libcrypto only
# for the track tokens' MAC).
file(GLOB FABLOC_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(fabloc_core STATIC ${FABLOC_CORE_SOURCES})
target_include_directories(fabloc_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fabloc_core PUBLIC Threads::Threads PRIVATE ZLIB::ZLIB Eigen3::Eigen OpenSSL::Crypto)
target_compile_options(fabloc_core PRIVATE $<$<CONFIG:Release>:-O3 -march=x86-64-v2>)
