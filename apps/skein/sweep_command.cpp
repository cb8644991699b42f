// `skein sweep SWEEP.yaml`: every configuration of a sweep file × its trials, into one directory
// (steps.csv, summary.csv, a figure per swept key), all or nothing. Trials run on this machine's
// threads, or on a Dask cluster (--scheduler) through the Python package's runner
// (`python3 -m skein sweep-runner`, python/skein/sweeps.py), which streams the records back.
#include <fmt/format.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>

#include "commands.h"
#include "output.h"
#include "skein/io/sweep.h"
#include "skein/sim/sweep.h"

namespace fs = std::filesystem;

namespace skein::cli {
namespace {

struct SweepArgs {
  std::string file, out, scheduler;
  std::optional<int> threads, trials;
  double convergence = 5.0;
  bool no_plots = false;
};

std::atomic<bool> interrupted{false};
extern "C" void on_interrupt(int) { interrupted = true; }

/// Ctrl-C (SIGINT) and SIGTERM set `interrupted` instead of killing the process, for the
/// lifetime of the guard: the sweep stops and nothing is written.
class InterruptGuard {
 public:
  InterruptGuard() {
    struct sigaction sa {};
    sa.sa_handler = on_interrupt;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;  // no SA_RESTART: a blocking read returns EINTR
    ::sigaction(SIGINT, &sa, &old_int_);
    ::sigaction(SIGTERM, &sa, &old_term_);
  }
  ~InterruptGuard() {
    ::sigaction(SIGINT, &old_int_, nullptr);
    ::sigaction(SIGTERM, &old_term_, nullptr);
  }

 private:
  struct sigaction old_int_ {}, old_term_ {};
};

/// Reads exactly n bytes (false at end of stream); throws SweepCancelled when interrupted.
bool read_exact(int fd, char* data, std::size_t n) {
  while (n > 0) {
    const ssize_t got = ::read(fd, data, n);
    if (got < 0 && errno == EINTR) {
      if (interrupted) throw SweepCancelled();
      continue;
    }
    if (got < 0) throw std::runtime_error(fmt::format("reading the sweep runner: {}", std::strerror(errno)));
    if (got == 0) return false;
    data += got;
    n -= static_cast<std::size_t>(got);
  }
  return true;
}

/// A line of the runner's stream, without its '\n' (nullopt at end of stream).
std::optional<std::string> read_line(int fd) {
  std::string line;
  char c = 0;
  for (;;) {
    if (!read_exact(fd, &c, 1)) return line.empty() ? std::nullopt : std::optional<std::string>(line);
    if (c == '\n') return line;
    line += c;
    if (line.size() > 256) throw std::runtime_error("the sweep runner wrote a malformed stream");
  }
}

/// The tasks for the runner: each configuration's scenario and trial count.
std::string runner_tasks(const SweepPlan& plan, const std::vector<Scenario>& scenarios, double convergence_m) {
  nlohmann::json tasks = nlohmann::json::array();
  for (const SweepConfiguration& c : plan.configurations)
    tasks.push_back({{"configuration", c.index},
                     {"scenario", c.scenario_yaml},
                     {"source", c.source},
                     {"trials", scenarios[c.index].simulation.trials}});
  return nlohmann::json{{"convergence_m", convergence_m}, {"configurations", tasks}}.dump();
}

/// Every trial on the Dask cluster at `scheduler`, reduced here as the records arrive.
std::vector<SimulationResult> run_on_cluster(const SweepPlan& plan, const std::vector<Scenario>& scenarios,
                                             const SweepArgs& a, const std::function<void(int, int)>& progress) {
  int to_child[2], from_child[2];
  if (::pipe(to_child) != 0 || ::pipe(from_child) != 0) throw std::runtime_error("cannot create the runner's pipes");
  const std::string python = python_interpreter();
  std::vector<std::string> argv_s{python, "-m", "skein", "sweep-runner", "--scheduler", a.scheduler};
  std::vector<char*> argv;
  for (auto& s : argv_s) argv.push_back(s.data());
  argv.push_back(nullptr);
  const std::string pythonpath = python_package_path().string();
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("cannot start the sweep runner");
  if (pid == 0) {
    ::dup2(to_child[0], STDIN_FILENO);
    ::dup2(from_child[1], STDOUT_FILENO);
    for (int fd : {to_child[0], to_child[1], from_child[0], from_child[1]}) ::close(fd);
    const char* old = std::getenv("PYTHONPATH");
    const std::string path = old && *old ? pythonpath + ":" + old : pythonpath;
    ::setenv("PYTHONPATH", path.c_str(), 1);
    ::execvp(argv[0], argv.data());
    ::_exit(127);
  }
  ::close(to_child[0]);
  ::close(from_child[1]);
  struct Child {  // ends the runner on every way out of this function
    pid_t pid;
    int in, out;
    bool reaped = false;
    int wait() {
      int status = 0;
      while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
      }
      reaped = true;
      return status;
    }
    ~Child() {
      if (in >= 0) ::close(in);
      ::close(out);
      if (!reaped) {
        ::kill(pid, SIGTERM);
        wait();
      }
    }
  } child{pid, to_child[1], from_child[0]};
  const std::string tasks = runner_tasks(plan, scenarios, a.convergence);
  std::signal(SIGPIPE, SIG_IGN);
  for (std::size_t at = 0; at < tasks.size();) {
    const ssize_t n = ::write(child.in, tasks.data() + at, tasks.size() - at);
    if (n < 0 && errno == EINTR && !interrupted) continue;
    if (interrupted) throw SweepCancelled();
    if (n < 0) break;  // the runner ended early: its exit status tells why
    at += static_cast<std::size_t>(n);
  }
  ::close(child.in);
  child.in = -1;
  SweepReducer reducer(scenarios);
  std::string bytes;
  bool done = false;
  while (const auto line = read_line(child.out)) {
    if (*line == "done") {
      done = true;
      break;
    }
    int configuration = -1;
    std::size_t size = 0;
    if (std::sscanf(line->c_str(), "record %d %zu", &configuration, &size) != 2 || size > (std::size_t{1} << 34))
      throw std::runtime_error(fmt::format("the sweep runner wrote a malformed line: \"{}\"", *line));
    bytes.resize(size);
    if (!read_exact(child.out, bytes.data(), size)) break;
    reducer.add(configuration, decode_trial_record(bytes));
    if (progress) progress(static_cast<int>(reducer.merged()), static_cast<int>(reducer.total()));
  }
  const int status = child.wait();
  if (interrupted) throw SweepCancelled();
  if (!done || !WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error(fmt::format("the sweep runner ({} -m skein sweep-runner, PYTHONPATH={}) failed (exit {})", python,
                                         pythonpath, WIFEXITED(status) ? WEXITSTATUS(status) : -1));
  return reducer.finish();
}

/// File name of a swept key's figure.
std::string figure_name(const std::string& key) { return "sweep-" + key + ".png"; }

}  // namespace

Command add_sweep_command(CLI::App& app) {
  auto a = std::make_shared<SweepArgs>();
  CLI::App* cmd = app.add_subcommand(
      "sweep",
      "A parameter sweep (docs/sweeps.md): every configuration of SWEEP.yaml × its trials; steps.csv, summary.csv "
      "and a figure per swept key into --out, all or nothing.");
  cmd->add_option("sweep", a->file, "sweep YAML file")->required();
  cmd->add_option("--out", a->out, "output directory (default: out/sweep-<sweep name>)");
  cmd->add_option("--trials", a->trials, "override the trials of every configuration")->check(CLI::PositiveNumber);
  cmd->add_option("--threads", a->threads, "worker threads on this machine (default: all cores)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--scheduler", a->scheduler,
                  "run the trials on the Dask cluster at this scheduler address (tcp://HOST:PORT) instead");
  cmd->add_option("--convergence", a->convergence,
                  "a UAV has converged when it ends within this distance of its target [m]")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_flag("--no-plots", a->no_plots, "no figures (no matplotlib needed)");
  return [a]() -> int {
    const SweepPlan plan = load_sweep(a->file);
    std::vector<Scenario> scenarios = sweep_scenarios(plan);
    if (a->trials)
      for (Scenario& s : scenarios) s.simulation.trials = *a->trials;
    long total = 0;
    for (const Scenario& s : scenarios) total += s.simulation.trials;
    const fs::path out = a->out.empty() ? fs::path("out") / ("sweep-" + plan.name) : fs::path(a->out);
    const auto progress = progress_bar(plan.name);
    InterruptGuard guard;
    std::vector<SimulationResult> results;
    int workers = 0;
    double seconds = 0.0;
    try {
      if (a->scheduler.empty()) {
        SweepOptions opt;
        opt.threads = a->threads.value_or(0);
        opt.convergence_m = a->convergence;
        opt.cancel = &interrupted;
        if (progress) opt.progress = [&](long done, long all) { progress(static_cast<int>(done), static_cast<int>(all)); };
        SweepResult r = run_sweep(scenarios, opt);
        results = std::move(r.results);
        workers = r.workers;
        seconds = r.seconds;
      } else {
        const auto t0 = std::chrono::steady_clock::now();
        results = run_on_cluster(plan, scenarios, *a, progress);
        seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      }
    } catch (const SweepCancelled&) {
      std::cerr << "\nskein sweep: interrupted; nothing written\n";
      return 130;
    }
    write_all_or_nothing(out, [&](const fs::path& dir) {
      write_text(dir / "steps.csv", sweep_steps_csv(plan, results));
      write_text(dir / "summary.csv", sweep_summary_csv(plan, results));
      if (!a->no_plots)
        for (const std::string& key : plan.keys)
          run_plot("sweep", {(dir / "summary.csv").string(), key, (dir / figure_name(key)).string(), "--title",
                             fmt::format("{}: {}", plan.name, key)});
    });
    fmt::print("{}: {} configuration(s) × trials = {} trials ", plan.name, plan.configurations.size(), total);
    if (a->scheduler.empty()) fmt::print("on {} thread(s)", workers);
    else fmt::print("on the cluster at {}", a->scheduler);
    fmt::print(" in {:.2f} s\nwrote {}\n", seconds, fs::absolute(out).lexically_normal().string());
    return kSuccess;
  };
}

}  // namespace skein::cli
