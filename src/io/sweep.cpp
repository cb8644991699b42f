#include "skein/io/sweep.h"

#include <fmt/format.h>

#include <cctype>
#include <map>
#include <set>

#include "io/yaml_document.h"
#include "skein/core/error.h"

namespace skein {
namespace {

namespace fs = std::filesystem;

/// A value as it is written in the file: a scalar's text, otherwise the value in flow style.
std::string value_text(const YAML::Node& v) {
  if (v.IsScalar()) return v.Scalar();
  YAML::Emitter e;
  e.SetMapFormat(YAML::Flow);
  e.SetSeqFormat(YAML::Flow);
  e << v;
  return e.c_str();
}

/// One grid: key paths and their values, in the file's order.
using Grid = std::vector<std::pair<std::string, std::vector<YAML::Node>>>;

class SweepReader {
 public:
  SweepReader(std::string source, fs::path base_dir) : source_(std::move(source)), base_dir_(std::move(base_dir)) {}

  SweepPlan read(const YAML::Node& root) {
    if (!root.IsMap()) fail("", "expected a map with `scenario` and `grid` (or `grids`)");
    static const std::set<std::string> known = {"version", "name", "scenario", "trials", "set", "grid", "grids"};
    for (const auto& kv : root) {
      const std::string key = kv.first.Scalar();
      if (!known.count(key))
        fail(key, "unknown key; expected version, name, scenario, trials, set, grid or grids");
    }
    if (root["version"] && (!root["version"].IsScalar() || root["version"].Scalar() != "1"))
      fail("version", "expected 1");
    SweepPlan plan;
    plan.file = source_;
    plan.name = fs::path(source_).stem().string();
    if (const YAML::Node n = root["name"]) {
      if (!n.IsScalar() || n.Scalar().empty()) fail("name", "expected a non-empty string");
      plan.name = n.Scalar();
    }
    std::vector<Grid> grids = read_grids(root);
    // Fixed overrides: trials, then set.
    Grid fixed;
    if (const YAML::Node t = root["trials"]) {
      if (!t.IsScalar()) fail("trials", "expected a positive integer");
      fixed.push_back({"simulation.trials", {t}});
    }
    if (const YAML::Node set = root["set"]) {
      if (!set.IsMap()) fail("set", "expected a map of key paths to values");
      for (const auto& kv : set) fixed.push_back({check_path("set", kv.first.Scalar()), {kv.second}});
    }
    for (const Grid& g : grids)
      for (const auto& [key, values] : g)
        if (std::find(plan.keys.begin(), plan.keys.end(), key) == plan.keys.end()) plan.keys.push_back(key);
    for (std::size_t gi = 0; gi < grids.size(); ++gi) expand(root, fixed, grids[gi], plan);
    return plan;
  }

 private:
  [[noreturn]] void fail(const std::string& key, const std::string& message) const {
    throw InputError(source_, key, message);
  }

  /// `key` when it is names joined by dots, each [A-Za-z_][A-Za-z0-9_]*; InputError(where) otherwise.
  std::string check_path(const std::string& where, const std::string& key) const {
    bool ok = !key.empty();
    bool start = true;  // at the first character of a name
    for (const char c : key) {
      const bool letter = std::isalpha(static_cast<unsigned char>(c)) || c == '_';
      if (c == '.') {
        ok = ok && !start;
        start = true;
      } else {
        ok = ok && (letter || (!start && std::isdigit(static_cast<unsigned char>(c))));
        start = false;
      }
    }
    if (!ok || start)
      fail(where, fmt::format("\"{}\" is not a key path; expected names joined by dots (e.g. sensing.ranging.sigma_sh_db)", key));
    return key;
  }

  Grid read_grid(const YAML::Node& g, const std::string& where) const {
    if (!g.IsMap() || g.size() == 0) fail(where, "expected a map of key paths to non-empty lists of values");
    Grid grid;
    for (const auto& kv : g) {
      const std::string key = check_path(where, kv.first.Scalar());
      const std::string at = where + "." + key;
      if (!kv.second.IsSequence() || kv.second.size() == 0) fail(at, "expected a non-empty list of values");
      std::vector<YAML::Node> values;
      for (const auto& v : kv.second) {
        if (key == "scenario" && !v.IsScalar()) fail(at, "expected a list of scenario file paths");
        values.push_back(v);
      }
      grid.push_back({key, std::move(values)});
    }
    return grid;
  }

  std::vector<Grid> read_grids(const YAML::Node& root) const {
    const YAML::Node grid = root["grid"], grids = root["grids"];
    if (grid && grids) fail("grids", "expected either `grid` or `grids`, not both");
    if (!grid && !grids) fail("", "expected `grid` (a map of key paths to lists of values) or `grids` (a list of such maps)");
    std::vector<Grid> out;
    if (grid) out.push_back(read_grid(grid, "grid"));
    if (grids) {
      if (!grids.IsSequence() || grids.size() == 0) fail("grids", "expected a non-empty list of grids");
      for (std::size_t i = 0; i < grids.size(); ++i) out.push_back(read_grid(grids[i], fmt::format("grids[{}]", i)));
    }
    return out;
  }

  /// The base scenario document of a path written in the sweep file (cached).
  const YAML::Node& base(const std::string& written, const std::string& key) {
    auto it = bases_.find(written);
    if (it != bases_.end()) return it->second.second;
    const fs::path file = fs::path(written).is_absolute() ? fs::path(written) : base_dir_ / written;
    std::string text;
    try {
      text = read_input_file(file, "a scenario file");
    } catch (const InputError& e) {
      fail(key, fmt::format("scenario \"{}\": {}", written, e.what()));
    }
    YAML::Node doc = load_yaml_document(text, file.string());
    if (!doc.IsMap()) fail(key, fmt::format("scenario \"{}\": expected a map", written));
    if (!doc["name"]) doc["name"] = file.stem().string();
    return bases_.emplace(written, std::make_pair(file.string(), doc)).first->second.second;
  }

  /// Sets `value` at the dotted `path` of `doc`, creating maps on the way.
  void set(YAML::Node doc, const std::string& path, const YAML::Node& value, const std::string& where) const {
    std::size_t from = 0;
    std::string walked;
    for (;;) {
      const std::size_t dot = path.find('.', from);
      const std::string part = path.substr(from, dot == std::string::npos ? std::string::npos : dot - from);
      if (dot == std::string::npos) {
        doc[part] = YAML::Clone(value);
        return;
      }
      walked += (walked.empty() ? "" : ".") + part;
      if (!doc[part] || doc[part].IsNull()) doc[part] = YAML::Node(YAML::NodeType::Map);
      YAML::Node next = doc[part];
      if (!next.IsMap()) fail(where, fmt::format("cannot set {}: the scenario's `{}` is not a map", path, walked));
      doc.reset(next);
      from = dot + 1;
    }
  }

  void expand(const YAML::Node& root, const Grid& fixed, const Grid& grid, SweepPlan& plan) {
    std::vector<std::size_t> at(grid.size(), 0);
    for (;;) {
      if (plan.configurations.size() >= static_cast<std::size_t>(kMaxSweepConfigurations))
        fail("grid", fmt::format("more than {} configurations", kMaxSweepConfigurations));
      SweepConfiguration c;
      c.index = static_cast<int>(plan.configurations.size());
      c.values.assign(plan.keys.size(), "");
      std::string scenario_path, scenario_key = "scenario";
      if (root["scenario"]) {
        if (!root["scenario"].IsScalar()) fail("scenario", "expected a scenario file path");
        scenario_path = root["scenario"].Scalar();
      }
      std::string label;
      for (std::size_t g = 0; g < grid.size(); ++g) {
        const auto& [key, values] = grid[g];
        const std::size_t slot = std::find(plan.keys.begin(), plan.keys.end(), key) - plan.keys.begin();
        c.values[slot] = value_text(values[at[g]]);
        label += fmt::format("{}{}={}", label.empty() ? "" : ", ", key, c.values[slot]);
        if (key == "scenario") scenario_path = values[at[g]].Scalar();
      }
      if (scenario_path.empty()) fail("scenario", "expected the base scenario file (or `scenario` in the grid)");
      YAML::Node doc = YAML::Clone(base(scenario_path, scenario_key));
      c.source = fmt::format("{}: configuration {} ({})", source_, c.index, label);
      for (const auto& [key, values] : fixed) set(doc, key, values[0], "set");
      for (std::size_t g = 0; g < grid.size(); ++g)
        if (grid[g].first != "scenario") set(doc, grid[g].first, grid[g].second[at[g]], "grid");
      YAML::Emitter e;
      e << doc;
      c.scenario_yaml = std::string(e.c_str()) + "\n";
      c.scenario_name = configuration_scenario(c).name;  // every configuration is checked before anything runs
      plan.configurations.push_back(std::move(c));
      // Next index of the Cartesian product, the last key fastest.
      std::size_t g = grid.size();
      while (g > 0 && ++at[g - 1] == grid[g - 1].second.size()) at[--g] = 0;
      if (g == 0) return;
    }
  }

  std::string source_;
  fs::path base_dir_;
  std::map<std::string, std::pair<std::string, YAML::Node>> bases_;
};

}  // namespace

SweepPlan parse_sweep(const std::string& yaml_text, const std::string& source, const fs::path& base_dir) {
  const YAML::Node root = load_yaml_document(yaml_text, source);
  try {
    return SweepReader(source, base_dir).read(root);
  } catch (const YAML::Exception& e) {
    throw InputError(source, "", fmt::format("unexpected YAML error: {}", e.what()));
  }
}

SweepPlan load_sweep(const fs::path& file) {
  return parse_sweep(read_input_file(file, "a sweep file"), file.string(), file.parent_path());
}

Scenario configuration_scenario(const SweepConfiguration& c) { return parse_scenario(c.scenario_yaml, c.source); }

}  // namespace skein
