// Running external programs (ffmpeg, gnuplot) without a shell.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace plateau::render_detail {

/// The first executable file called `name` in the directories of $PATH, if any.
std::optional<std::filesystem::path> find_executable(std::string_view name);

/// Runs `argv` (argv[0] is the program path) and waits for it. When `output` is given, the
/// program's standard output is captured into it; when `quiet` is set, its standard error is
/// discarded. Returns the exit status (128 + signal number if killed, -1 if it could not start).
int run_process(const std::vector<std::string>& argv, std::string* output = nullptr,
                bool quiet = false);

}  // namespace plateau::render_detail
