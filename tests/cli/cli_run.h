#pragma once
// Runs the `skein` command line of the build (SKEIN_CLI) for the end-to-end tests.
#include <sys/wait.h>

#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <string>

namespace skein::test {

struct CliRun {
  int code;
  std::string out;  // stdout and stderr
};

/// `skein ARGS`, with `env` (e.g. "SKEIN_SCENARIOS=/x") before it: its exit code and output.
inline CliRun run(const std::string& args, const std::string& env = "") {
  const std::string cmd = env + " " + std::string(SKEIN_CLI) + " " + args + " 2>&1";
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return {-1, ""};
  std::string out;
  std::array<char, 4096> buf{};
  while (std::size_t n = std::fread(buf.data(), 1, buf.size(), p)) out.append(buf.data(), n);
  const int status = ::pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, out};
}

/// An empty path under the temporary directory for this test process's outputs (removed if
/// an earlier run left it).
inline std::filesystem::path fresh_dir(const std::string& name) {
  const std::filesystem::path d =
      std::filesystem::temp_directory_path() / ("skein-test-" + name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  return d;
}

}  // namespace skein::test
