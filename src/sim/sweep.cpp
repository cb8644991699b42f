#include "skein/sim/sweep.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>

#include "skein/sim/reference.h"

namespace skein {
namespace {

/// A CSV cell: quoted when it holds a comma, a quote or a line break.
std::string cell(const std::string& v) {
  if (v.find_first_of(",\"\n\r") == std::string::npos) return v;
  std::string q(1, '"');
  for (char c : v) {
    if (c == '"') q.push_back('"');
    q.push_back(c);
  }
  q.push_back('"');
  return q;
}

/// A number at full precision (shortest text that reads back the same double); "" if not finite.
std::string number(double v) { return std::isfinite(v) ? fmt::format("{}", v) : std::string(); }

std::string key_header(const SweepPlan& plan) {
  std::string h = "configuration";
  for (const std::string& k : plan.keys) {
    h += ',';
    h += cell(k);
  }
  return h;
}

std::string key_cells(const SweepConfiguration& c) {
  std::string row = fmt::format("{}", c.index);
  for (const std::string& v : c.values) {
    row += ',';
    row += cell(v);
  }
  return row;
}

void check_result_sizes(const SweepPlan& plan, const std::vector<SimulationResult>& results) {
  if (results.size() != plan.configurations.size())
    throw std::invalid_argument(fmt::format("sweep tables: {} results for {} configurations", results.size(),
                                            plan.configurations.size()));
}

// Record encoding: "SKTR" magic, u32 version, then the fields in declaration order; vectors as
// u64 length + elements. Little-endian (the only byte order skein builds for).
constexpr char kMagic[4] = {'S', 'K', 'T', 'R'};
constexpr std::uint32_t kRecordVersion = 1;

class Writer {
 public:
  template <class T>
  void put(const T& v) {
    out.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  template <class T>
  void put_vector(const std::vector<T>& v) {
    put<std::uint64_t>(v.size());
    out.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  std::string out;
};

class Reader {
 public:
  explicit Reader(std::string_view in) : in_(in) {}
  template <class T>
  T get() {
    T v;
    take(&v, sizeof v);
    return v;
  }
  template <class T>
  std::vector<T> get_vector() {
    const auto n = get<std::uint64_t>();
    if (n > (in_.size() - at_) / sizeof(T)) bad("a vector longer than the bytes left");
    std::vector<T> v(static_cast<std::size_t>(n));
    take(v.data(), v.size() * sizeof(T));
    return v;
  }
  bool at_end() const { return at_ == in_.size(); }
  [[noreturn]] static void bad(const char* what) {
    throw std::invalid_argument(fmt::format("not a trial record: {}", what));
  }

 private:
  void take(void* dst, std::size_t n) {
    if (n > in_.size() - at_) bad("truncated");
    if (n) std::memcpy(dst, in_.data() + at_, n);
    at_ += n;
  }
  std::string_view in_;
  std::size_t at_ = 0;
};

}  // namespace

SweepReducer::SweepReducer(const std::vector<Scenario>& scenarios) {
  for (const Scenario& s : scenarios) {
    reducers_.emplace_back(s);
    total_ += s.simulation.trials;
  }
}

void SweepReducer::add(int c, TrialRecord record) {
  if (c < 0 || c >= static_cast<int>(reducers_.size()))
    throw std::invalid_argument(fmt::format("SweepReducer: no configuration {}", c));
  TrialReducer& reducer = reducers_[c];
  const int before = reducer.merged();
  reducer.add(std::move(record));
  merged_ += reducer.merged() - before;
}

std::vector<SimulationResult> SweepReducer::finish() {
  if (merged_ != total_) throw std::logic_error(fmt::format("SweepReducer: {} of {} trials merged", merged_, total_));
  std::vector<SimulationResult> out;
  out.reserve(reducers_.size());
  for (TrialReducer& r : reducers_) out.push_back(r.finish());
  return out;
}

std::vector<Scenario> sweep_scenarios(const SweepPlan& plan) {
  std::vector<Scenario> out;
  out.reserve(plan.configurations.size());
  for (const SweepConfiguration& c : plan.configurations) {
    Scenario s = configuration_scenario(c);
    resolve_reference(s, c.source);
    out.push_back(std::move(s));
  }
  return out;
}

SweepResult run_sweep(const std::vector<Scenario>& scenarios, const SweepOptions& options) {
  const auto t0 = std::chrono::steady_clock::now();
  // The units of work in order: configuration-major, so that results complete early.
  std::vector<std::pair<int, int>> units;
  for (std::size_t c = 0; c < scenarios.size(); ++c)
    for (int m = 0; m < scenarios[c].simulation.trials; ++m) units.emplace_back(static_cast<int>(c), m);
  SweepReducer reducer(scenarios);
  SimulationOptions trial_options;
  trial_options.convergence_m = options.convergence_m;
  if (options.cancel)
    trial_options.on_step = [cancel = options.cancel](int, const ClosedLoop&) {
      if (cancel->load()) throw SweepCancelled();
    };
  std::mutex mutex;
  std::atomic<std::size_t> next{0};
  std::exception_ptr failure;
  auto worker = [&]() {
    for (std::size_t u = next++; u < units.size(); u = next++) {
      if (options.cancel && options.cancel->load()) {
        next = units.size();
        return;
      }
      const auto [c, m] = units[u];
      try {
        TrialRecord record = run_trial(scenarios[c], m, trial_options);
        std::lock_guard<std::mutex> lock(mutex);
        reducer.add(c, std::move(record));
        if (options.progress) options.progress(reducer.merged(), reducer.total());
      } catch (...) {
        std::lock_guard<std::mutex> lock(mutex);
        if (!failure) failure = std::current_exception();
        next = units.size();
        return;
      }
    }
  };
  const long hw = static_cast<long>(std::max(1u, std::thread::hardware_concurrency()));
  const int threads =
      static_cast<int>(std::clamp<long>(options.threads > 0 ? options.threads : hw, 1, std::max<long>(1, units.size())));
  {
    std::vector<std::jthread> pool;
    for (int t = 1; t < threads; ++t) pool.emplace_back(worker);
    worker();
  }
  if (options.cancel && options.cancel->load()) throw SweepCancelled();
  if (failure) std::rethrow_exception(failure);
  SweepResult r;
  r.results = reducer.finish();
  r.workers = threads;
  r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return r;
}

std::string sweep_steps_csv(const SweepPlan& plan, const std::vector<SimulationResult>& results) {
  check_result_sizes(plan, results);
  std::string csv = key_header(plan) + ",k,rmse_m,estimation_rmse_m,estimation_rmse_se_m,bound_rmse_m\n";
  for (std::size_t c = 0; c < results.size(); ++c) {
    const SimulationResult& r = results[c];
    const std::string keys = key_cells(plan.configurations[c]);
    for (std::size_t k = 0; k < r.rmse_m.size(); ++k)
      csv += fmt::format("{},{},{},{},{},{}\n", keys, k, number(r.rmse_m[k]), number(r.estimation_rmse_m[k]),
                         number(r.estimation_rmse_se_m[k]), r.bound_rmse_m.empty() ? "" : number(r.bound_rmse_m[k]));
  }
  return csv;
}

std::string sweep_summary_csv(const SweepPlan& plan, const std::vector<SimulationResult>& results) {
  check_result_sizes(plan, results);
  std::string csv = key_header(plan) +
                    ",scenario_name,trials,steps,final_rmse_m,final_estimation_rmse_m,final_bound_rmse_m,min_separation_m,"
                    "separation_violations,min_clearance_m,clearance_violations,unobservable_steps,not_converged_trials\n";
  for (std::size_t c = 0; c < results.size(); ++c) {
    const SimulationResult& r = results[c];
    const SweepConfiguration& config = plan.configurations[c];
    csv += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{}\n", key_cells(config), cell(config.scenario_name),
                       r.trials, r.steps, number(r.final_rmse_m), number(r.estimation_rmse_m.back()),
                       r.bound_rmse_m.empty() ? "" : number(r.bound_rmse_m.back()), number(r.min_separation_m),
                       r.separation_violations, number(r.min_clearance_m), r.clearance_violations,
                       r.unobservable_steps, r.not_converged_trials);
  }
  return csv;
}

std::string encode_trial_record(const TrialRecord& t) {
  Writer w;
  w.out.append(kMagic, sizeof kMagic);
  w.put(kRecordVersion);
  w.put<std::int64_t>(t.trial);
  w.put_vector(t.err2);
  w.put_vector(t.est2);
  w.put_vector(t.bound);
  w.put(t.min_separation_m);
  w.put<std::int64_t>(t.separation_violations);
  w.put(t.min_clearance_m);
  w.put<std::int64_t>(t.clearance_violations);
  w.put<std::int64_t>(t.unobservable_steps);
  w.put_vector(t.not_converged);
  for (int v : {t.control.activated, t.control.projected, t.control.slides, t.control.stopped})
    w.put<std::int64_t>(v);
  return std::move(w.out);
}

TrialRecord decode_trial_record(std::string_view bytes) {
  Reader r(bytes);
  char magic[4];
  for (char& c : magic) c = r.get<char>();
  if (std::memcmp(magic, kMagic, sizeof kMagic) != 0) Reader::bad("wrong magic");
  if (r.get<std::uint32_t>() != kRecordVersion) Reader::bad("unknown version");
  TrialRecord t;
  t.trial = static_cast<int>(r.get<std::int64_t>());
  t.err2 = r.get_vector<double>();
  t.est2 = r.get_vector<double>();
  t.bound = r.get_vector<double>();
  t.min_separation_m = r.get<double>();
  t.separation_violations = static_cast<long>(r.get<std::int64_t>());
  t.min_clearance_m = r.get<double>();
  t.clearance_violations = static_cast<long>(r.get<std::int64_t>());
  t.unobservable_steps = static_cast<long>(r.get<std::int64_t>());
  t.not_converged = r.get_vector<char>();
  for (int* v : {&t.control.activated, &t.control.projected, &t.control.slides, &t.control.stopped})
    *v = static_cast<int>(r.get<std::int64_t>());
  if (!r.at_end()) Reader::bad("trailing bytes");
  return t;
}

}  // namespace skein
