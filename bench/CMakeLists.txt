# Benchmarks (Google Benchmark): one executable per bench/*.cpp, not part of CI.
# Build with -DMLSR_BUILD_BENCH=ON; run all with scripts/bench.sh.
find_package(benchmark REQUIRED)
file(GLOB bench_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(source ${bench_sources})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE mlsr_plots benchmark::benchmark benchmark::benchmark_main)
  target_compile_definitions(${name} PRIVATE MLSR_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
endforeach()
