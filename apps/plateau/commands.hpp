// Each sub-command of the `plateau` binary registers itself on the CLI11 app. A command's
// callback throws plateau::InputError for bad input (exit 2) and SimulationError for a failed
// run (exit 1); main() maps exceptions to exit codes and prints the message.
#pragma once

#include <CLI/CLI.hpp>

namespace plateau::cli {

/// Exit code requested by a command callback (0 unless set).
int& exit_code();

void register_run_command(CLI::App& app);
void register_scenes_command(CLI::App& app);
void register_measure_command(CLI::App& app);
void register_render_command(CLI::App& app);
void register_plot_command(CLI::App& app);
void register_bench_command(CLI::App& app);

}  // namespace plateau::cli
