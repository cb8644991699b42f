#include "output.h"

#include "skein/estimation/ml.h"

#include <fmt/format.h>
#include <unistd.h>

#include <array>
#include <charconv>
#include <cmath>
#include <numbers>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <random>
#include <stdexcept>
#include <sys/wait.h>

namespace fs = std::filesystem;

namespace skein::cli {

void write_text(const fs::path& file, const std::string& text) {
  // Write beside the target, then rename: a reader never sees half a file.
  const fs::path tmp = fs::path(file.string() + fmt::format(".tmp-{}", ::getpid()));
  std::ofstream os(tmp, std::ios::binary);
  os << text;
  os.close();
  if (!os) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw std::runtime_error(fmt::format("cannot write {}", file.string()));
  }
  fs::rename(tmp, file);
}

void write_all_or_nothing(const fs::path& out, const std::function<void(const fs::path&)>& produce) {
  const fs::path target = fs::absolute(out).lexically_normal();
  const fs::path parent = target.parent_path();
  fs::create_directories(parent);
  std::random_device rd;
  const std::string tag = fmt::format("{}.{:x}", ::getpid(), rd());
  const fs::path staging = parent / fmt::format(".{}.staging-{}", target.filename().string(), tag);
  const fs::path retired = parent / fmt::format(".{}.retired-{}", target.filename().string(), tag);
  fs::create_directory(staging);
  try {
    produce(staging);
    if (fs::exists(target)) {
      if (!fs::is_directory(target)) throw std::runtime_error(fmt::format("{} exists and is not a directory", target.string()));
      // Keep what this run does not replace (e.g. figures of an earlier run with --only).
      for (const auto& entry : fs::directory_iterator(target)) {
        const fs::path dest = staging / entry.path().filename();
        if (!fs::exists(dest)) fs::copy(entry.path(), dest, fs::copy_options::recursive);
      }
      fs::rename(target, retired);
      fs::rename(staging, target);
      fs::remove_all(retired);
    } else {
      fs::rename(staging, target);
    }
  } catch (...) {
    std::error_code ec;
    fs::remove_all(staging, ec);
    throw;
  }
}

ReferenceChoice check_reference(Scenario& s, const std::string& file) {
  const ReferenceChoice c = resolve_reference(s, file);
  if (const auto warning = reference_warning(c)) fmt::print(stderr, "{}: warning: {}\n", file, *warning);
  return c;
}

void warn_of_the_model(const Scenario& s, const std::string& file, EstimatorKind estimator) {
  const SensorModel model = SensorModel::from(s.sensing);
  std::vector<std::string> caveats;
  if (estimator == EstimatorKind::ml)
    if (auto c = snapshot_ml_caveat(model)) caveats.push_back(std::move(*c));
  if (estimator == EstimatorKind::ml || estimator == EstimatorKind::smoother)
    if (auto c = range_shortening_caveat(model)) caveats.push_back(std::move(*c));
  for (const std::string& c : caveats) fmt::print(stderr, "{}: warning: {}\n", file, c);
}

std::string id_summary(std::vector<int> ids, std::size_t runs) {
  std::sort(ids.begin(), ids.end());
  ids.erase(std::unique(ids.begin(), ids.end()), ids.end());
  std::string out = fmt::format("{}:", ids.size());
  std::size_t shown = 0, total = 0;
  for (std::size_t a = 0; a < ids.size();) {
    std::size_t b = a;
    while (b + 1 < ids.size() && ids[b + 1] == ids[b] + 1) ++b;
    if (shown < runs) {
      out += fmt::format("{} {}", shown ? "," : "", a == b ? fmt::format("{}", ids[a]) : fmt::format("{}–{}", ids[a], ids[b]));
      ++shown;
    }
    ++total;
    a = b + 1;
  }
  if (total > shown) out += fmt::format(", … and {} more run{}", total - shown, total - shown == 1 ? "" : "s");
  return out;
}

nlohmann::json crlb_json(const CrlbResult& result, const SensorModel& model, double heading_rad) {
  nlohmann::json j;
  j["model"] = to_string(model.model);
  j["xi"] = model.xi;
  j["noise"] = to_string(model.noise);
  if (model.ranging()) {
    auto spread = [](const range_law::Spread& s) { return nlohmann::json{{"sigma_m", s.sigma_m}, {"relative", s.relative}}; };
    j["range_spread"] = {{"los", spread(model.range_los)}, {"nlos", spread(model.range_nlos)}};
  }
  j["frame"] = "relative";
  j["rmse_m"] = result.rmse_m;
  j["heading_deg"] = std::isfinite(heading_rad) ? nlohmann::json(heading_rad * 180.0 / std::numbers::pi) : nlohmann::json();
  j["unobservable"] = result.unobservable;
  j["positive_definite"] = result.positive_definite;
  j["floored_eigenvalues"] = result.floored_eigenvalues;
  j["skipped_links"] = result.skipped_links;
  j["components"] = result.components;
  j["connected"] = result.components == 1;
  j["solver"] = result.sparse ? "sparse" : "dense";
  if (std::isfinite(model.max_range_m)) j["max_range_m"] = model.max_range_m;
  j["uavs"] = nlohmann::json::array();
  for (const UavBound& b : result.uavs) {
    nlohmann::json u;
    u["id"] = b.id;
    u["position"] = std::vector<double>(b.position.data(), b.position.data() + b.position.size());
    nlohmann::json cov = nlohmann::json::array();
    for (Eigen::Index r = 0; r < b.covariance.rows(); ++r) {
      std::vector<double> row(static_cast<std::size_t>(b.covariance.cols()));
      for (Eigen::Index c = 0; c < b.covariance.cols(); ++c) row[static_cast<std::size_t>(c)] = b.covariance(r, c);
      cov.push_back(row);
    }
    u["covariance"] = cov;
    u["ellipse"] = {{"semi_major_m", b.ellipse.semi_major_m},
                    {"semi_minor_m", b.ellipse.semi_minor_m},
                    {"angle_deg", b.ellipse.angle_deg}};
    u["observable"] = b.observable;
    j["uavs"].push_back(u);
  }
  return j;
}

namespace {

// skein's data (scenarios/, the plotting script): `<prefix>/share/skein` when the executable runs
// from an installed tree (found from /proc/self/exe through the install layout's bin → data path),
// else the source tree it was built from. `installed` names the file of the installed layout,
// `source` the same file in the source tree.
fs::path data_path(const fs::path& installed, const fs::path& source) {
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path candidate = (exe.parent_path() / SKEIN_BIN_TO_DATA / installed).lexically_normal();
    if (fs::exists(candidate, ec)) return candidate;
  }
  return fs::path(SKEIN_SOURCE_DIR) / source;
}

}  // namespace

fs::path scenario_dir() {
  if (const char* env = std::getenv("SKEIN_SCENARIOS")) return env;
  return data_path("scenarios", "scenarios");
}

std::string python_interpreter() {
  const char* env = std::getenv("SKEIN_PYTHON");
  return env ? env : (fs::exists("/usr/bin/python3") ? "/usr/bin/python3" : "python3");
}

fs::path python_package_path() {
  if (const char* env = std::getenv("SKEIN_PYTHONPATH")) return env;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    const fs::path installed = (exe.parent_path() / SKEIN_BIN_TO_PYTHON).lexically_normal();
    if (fs::exists(installed / "skein" / "__init__.py", ec)) return installed;
  }
  return SKEIN_PYTHON_BUILD_DIR;
}

void run_plot(const std::string& figure, const std::vector<std::string>& args) {
  const std::string python = python_interpreter();
  const fs::path script = data_path("skein_plot.py", fs::path("scripts") / "skein_plot.py");
  std::vector<std::string> argv_s{python, script.string(), figure};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : argv_s) argv.push_back(s.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error("cannot start the plotting script");
  if (pid == 0) {
    ::execvp(argv[0], argv.data());
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw std::runtime_error(fmt::format("plotting {} failed: {} {} (exit {}); is python3-matplotlib installed?",
                                         figure, python, script.string(), WIFEXITED(status) ? WEXITSTATUS(status) : -1));
}

}  // namespace skein::cli

namespace skein::cli {

namespace {

/// Appends `separator` and x with `precision` decimals: the characters of fmt's {:.Nf} (both
/// round the exact binary value correctly), by std::to_chars, which finds them in about half the
/// time. Non-finite values and those too long for the buffer go through fmt.
void append_fixed(std::string& out, char separator, double x, int precision) {
  out += separator;
  std::array<char, 64> buf;
  const auto [end, ec] = std::isfinite(x) ? std::to_chars(buf.data(), buf.data() + buf.size(), x,
                                                          std::chars_format::fixed, precision)
                                          : std::to_chars_result{buf.data(), std::errc::value_too_large};
  if (ec == std::errc())
    out.append(buf.data(), end);
  else
    fmt::format_to(std::back_inserter(out), "{:.{}f}", x, precision);
}

}  // namespace

std::string trajectory_csv(const Trajectory& t) {
  const bool three = !t.truth.empty() && t.truth[0].rows() == 3;
  std::string csv = three ? "k,uav,x,y,z,x_est,y_est,z_est,x_target,y_target,z_target\n"
                          : "k,uav,x,y,x_est,y_est,x_target,y_target\n";
  const std::size_t rows = t.truth.empty() ? 0 : t.truth.size() * static_cast<std::size_t>(t.truth[0].cols());
  csv.reserve(csv.size() + rows * (three ? 110 : 75));  // the digits of a formation of tens of metres
  for (std::size_t k = 0; k < t.truth.size(); ++k)
    for (Eigen::Index i = 0; i < t.truth[k].cols(); ++i) {
      fmt::format_to(std::back_inserter(csv), "{},{}", k, i + 1);
      for (const Points* p : {&t.truth[k], &t.estimate[k], &t.target[k]})
        for (Eigen::Index d = 0; d < p->rows(); ++d) append_fixed(csv, ',', (*p)(d, i), 6);
      csv += '\n';
    }
  return csv;
}

std::string rmse_csv(const std::vector<double>& rmse) {
  std::string csv = "k,rmse_m\n";
  for (std::size_t k = 0; k < rmse.size(); ++k) {
    fmt::format_to(std::back_inserter(csv), "{}", k);
    append_fixed(csv, ',', rmse[k], 6);
    csv += '\n';
  }
  return csv;
}

std::string obstacles_arg(const std::vector<Box>& obstacles) {
  if (obstacles.empty()) return "-";
  std::string s;
  for (const Box& b : obstacles) {
    s += s.empty() ? "" : ";";
    for (Eigen::Index c = 0; c < b.min.size(); ++c) s += fmt::format("{:g},", b.min[c]);
    for (Eigen::Index c = 0; c < b.max.size(); ++c) s += fmt::format("{}{:g}", c ? "," : "", b.max[c]);
  }
  return s;
}

std::string points_arg(const Points& p) {
  std::string s;
  for (Eigen::Index i = 0; i < p.cols(); ++i) {
    s += i ? ";" : "";
    for (Eigen::Index c = 0; c < p.rows(); ++c) s += fmt::format("{}{:.4f}", c ? "," : "", p(c, i));
  }
  return s;
}

std::function<void(int, int)> progress_bar(const std::string& label) {
  if (!::isatty(STDERR_FILENO)) return {};
  return [label](int done, int total) {
    const int width = 30;
    const int filled = total > 0 ? done * width / total : width;
    std::fprintf(stderr, "\r%s [%s%s] %d/%d trials", label.c_str(), std::string(static_cast<std::size_t>(filled), '#').c_str(),
                 std::string(static_cast<std::size_t>(width - filled), ' ').c_str(), done, total);
    if (done == total) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  };
}

}  // namespace skein::cli
