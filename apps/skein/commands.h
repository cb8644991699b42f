#pragma once
// The skein CLI's commands. Each registers itself on the CLI11 app and returns the
// callback that runs it.
#include <CLI/CLI.hpp>
#include <functional>

namespace skein::cli {

using Command = std::function<int()>;

Command add_crlb_command(CLI::App& app);
Command add_reproduce_command(CLI::App& app);
Command add_serve_command(CLI::App& app);
Command add_simulate_command(CLI::App& app);
Command add_sweep_command(CLI::App& app);
Command add_track_command(CLI::App& app);
Command add_localize_command(CLI::App& app);

}  // namespace skein::cli
