// The `plateau` binary: registers the sub-commands and maps failures to exit statuses
// (0 success, 1 simulation failure or internal error, 2 bad input or usage).
#include <exception>
#include <iostream>

#include "commands.hpp"
#include "plateau/error.hpp"
#include "plateau/memory.hpp"

namespace plateau::cli {

int& exit_code() {
  static int code = 0;
  return code;
}

}  // namespace plateau::cli

int main(int argc, char** argv) {
  plateau::keep_freed_memory();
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
