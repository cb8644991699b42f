// skein — joint anchor-free localization and formation navigation of UAV swarms.
// Exit codes: 0 success, 2 bad input (scenario file, arguments), 1 internal failure.
#include <fmt/format.h>

#include <CLI/CLI.hpp>
#include <exception>
#include <iostream>

#include "commands.h"
#include "output.h"
#include "skein/io/scenario.h"

int main(int argc, char** argv) {
  using namespace skein::cli;
  CLI::App app{"skein: joint anchor-free localization and formation navigation of UAV swarms"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "skein 0.1.0");
  const Command crlb = add_crlb_command(app);
  const Command simulate = add_simulate_command(app);
  const Command reproduce = add_reproduce_command(app);
  const Command serve = add_serve_command(app);
  const Command sweep = add_sweep_command(app);
  const Command track = add_track_command(app);
  const Command localize = add_localize_command(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::Success& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kBadInput;
  }
  try {
    if (app.got_subcommand("crlb")) return crlb();
    if (app.got_subcommand("simulate")) return simulate();
    if (app.got_subcommand("reproduce")) return reproduce();
    if (app.got_subcommand("serve")) return serve();
    if (app.got_subcommand("sweep")) return sweep();
    if (app.got_subcommand("track")) return track();
    if (app.got_subcommand("localize")) return localize();
    return kBadInput;
  } catch (const skein::InputError& e) {
    std::cerr << "skein: error: " << e.what() << "\n";
    return kBadInput;
  } catch (const std::exception& e) {
    std::cerr << "skein: internal error: " << e.what() << "\n";
    return kInternal;
  }
}
