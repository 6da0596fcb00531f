// The `plateau` binary: registers the sub-commands and maps failures to exit statuses
// (0 success, 1 simulation failure or internal error, 2 bad input or usage).
#include <malloc.h>

#include <climits>
#include <cstdlib>
#include <exception>
#include <iostream>

#include "commands.hpp"
#include "plateau/error.hpp"

namespace plateau::cli {

int& exit_code() {
  static int code = 0;
  return code;
}

}  // namespace plateau::cli

namespace {

/// Has the allocator keep freed memory for reuse rather than map each large array afresh. A step
/// allocates and frees the same large arrays (edge lists, grids, the limiter's and the volume
/// correction's work arrays) over and over, and each fresh page costs a fault: on the bubble of a
/// million vertices at one thread, 7.6 s per step against 6.7 s with the memory kept, which costs
/// about 6 % more peak memory (heap fragments that are no longer handed back). Any MALLOC_*
/// setting of the user's own (glibc's environment variables) is left to take effect instead.
void keep_freed_memory() {
  for (const char* name : {"MALLOC_MMAP_MAX_", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_", "MALLOC_TOP_PAD_"}) {
    if (std::getenv(name) != nullptr) return;
  }
  mallopt(M_MMAP_MAX, 0);             // large blocks come from the heap too, and return to it
  mallopt(M_TRIM_THRESHOLD, INT_MAX);  // the heap's free top is kept
  mallopt(M_TOP_PAD, 64 << 20);        // and grown in steps of 64 MiB
}

}  // namespace

int main(int argc, char** argv) {
  keep_freed_memory();
  namespace cli = plateau::cli;
  CLI::App app{"Plateau: soap films and foams by a hyperbolic geometric flow", "plateau"};
  app.require_subcommand(1);
  cli::register_run_command(app);
  cli::register_scenes_command(app);
  cli::register_measure_command(app);
  cli::register_render_command(app);
  cli::register_plot_command(app);
  cli::register_bench_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);  // --help
    std::cerr << "plateau: error: " << e.what() << " (see plateau --help)\n";
    return 2;
  } catch (const plateau::InputError& e) {
    std::cerr << "plateau: error: " << e.what() << "\n";
    return 2;
  } catch (const plateau::SimulationError& e) {
    std::cerr << "plateau: error: simulation failed: " << e.what() << "\n";
    return 1;
  } catch (const plateau::IoError& e) {
    std::cerr << "plateau: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "plateau: internal error: " << e.what() << "\n";
    return 1;
  }
  return cli::exit_code();
}
