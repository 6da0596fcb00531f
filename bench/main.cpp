// The microbenchmarks' entry point: Google Benchmark's, after the allocator setting the `plateau`
// binary makes (see keep_freed_memory()), so that kernels are timed as the simulator runs them.
#include <benchmark/benchmark.h>

#include "plateau/memory.hpp"

int main(int argc, char** argv) {
  plateau::keep_freed_memory();
  ::benchmark::Initialize(&argc, argv);
  if (::benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  ::benchmark::RunSpecifiedBenchmarks();
  ::benchmark::Shutdown();
  return 0;
}
