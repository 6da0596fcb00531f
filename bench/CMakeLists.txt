# Google Benchmark microbenchmarks of the kernels (one executable, bench/*.cpp), plus a ctest entry
# that runs each benchmark once at the smallest size so the benchmarks keep building and running.
find_package(benchmark REQUIRED)

file(GLOB PLATEAU_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(bench_plateau ${PLATEAU_BENCH_SOURCES})
target_compile_options(bench_plateau PRIVATE ${PLATEAU_WARNINGS})
target_include_directories(bench_plateau PRIVATE ${PROJECT_SOURCE_DIR}/src ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(bench_plateau PRIVATE plateau benchmark::benchmark)

if(PLATEAU_BUILD_TESTS)
  # Benchmarks are named BM_<kernel>/<resolution>; 8 is the smallest resolution.
  add_test(NAME bench_micro_once
           COMMAND bench_plateau --benchmark_min_time=0 --benchmark_filter=/8$)
  set_tests_properties(bench_micro_once PROPERTIES LABELS bench TIMEOUT 120)
endif()
