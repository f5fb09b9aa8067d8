# Google Benchmark programs (standalone, never part of the test suite): training on the full
# UJIIndoorLoc set, per-query localization (fast against reference engine), a tracked localize
# against a single-scan one, and synthetic sites of 1, 5 and 20 campuses (scale_bench). Run them from
# build/bin; FABLOC_BENCH_DATA overrides the bundled data file.
add_library(fabloc_bench_support STATIC bench_support.cc synthetic_campus.cc)
target_include_directories(fabloc_bench_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fabloc_bench_support PUBLIC fabloc_core benchmark::benchmark)
target_compile_definitions(fabloc_bench_support PRIVATE
  FABLOC_BUNDLED_DATA="${PROJECT_SOURCE_DIR}/data/ujiindoorloc-training.csv.gz")

foreach(bench training_bench localize_bench scale_bench track_bench)
  add_executable(${bench} ${bench}.cc)
  target_link_libraries(${bench} PRIVATE fabloc_bench_support)
endforeach()

# The HTTP localize body's decoding: the general proto3 JSON path against the lean reader.
add_executable(protocol_bench protocol_bench.cc)
target_link_libraries(protocol_bench PRIVATE fabloc_bench_support fabloc_server_lib)
