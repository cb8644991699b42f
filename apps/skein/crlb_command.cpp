// `skein crlb SCENARIO`: the anchor-free CRLB at the scenario's start positions.
#include <fmt/format.h>

#include <cmath>
#include <numbers>
#include <iostream>
#include <memory>
#include <optional>

#include "commands.h"
#include "output.h"
#include "skein/bounds/crlb.h"
#include "skein/core/frame.h"
#include "skein/io/scenario.h"

namespace skein::cli {
namespace {

struct CrlbArgs {
  std::string scenario;
  std::string model;
  std::optional<int> xi;
  std::string json;
  double sigma_max = 100.0;
  double scale = 1.0;
  std::string solver = "automatic";
};

std::string vec_string(const Vec& v) {
  std::string s = "(";
  for (Eigen::Index k = 0; k < v.size(); ++k) s += fmt::format("{}{:.2f}", k ? ", " : "", v[k]);
  return s + ")";
}

}  // namespace

namespace {

/// The table of `skein crlb`: the scenario and its links, each UAV's bound, the RMSE, the
/// heading's bound and the unobservable UAVs.
void print_crlb(const Scenario& s, const SensorModel& model, const Points& nodes, const std::vector<Link>& links,
                const CrlbResult& r, double heading) {
    const range_law::Spread& los = model.range_los;
    fmt::print("scenario {}: {} UAVs, model {} (xi = {}, {}{}), {} links ({} NLOS)\n", s.name, s.uav_count(),
               to_string(model.model), model.xi, to_string(model.noise),
               model.ranging() ? fmt::format(", LOS range σ(d) = {:g} m + {:g}·d", los.sigma_m, los.relative) : "",
               links.size(),
               std::count_if(links.begin(), links.end(), [](const Link& l) { return !l.los; }));
    fmt::print("relative frame: user at the origin, UAV 1 at {} (known{})\n", vec_string(nodes.col(1)),
               s.reference_rule == ReferenceRule::automatic
                   ? fmt::format("; uavs.reference: auto numbers UAV {} of the lists 1", s.reference)
                   : std::string());
    if (std::isfinite(model.max_range_m))
      fmt::print("sensing range {} m: measurement graph {}\n", model.max_range_m,
                 r.components == 1 ? std::string("connected")
                                   : fmt::format("in {} components (user's and {} cut off)", r.components,
                                                 r.components - 1));
    const bool three = nodes.rows() == 3;
    fmt::print("{:>4}  {:>22}  {:>9}  {:>9}  {}{:>10}  {:>10}  {:>9}\n", "UAV", "position [m]", "sigma_x", "sigma_y",
               three ? fmt::format("{:>9}  ", "sigma_z") : "", "semi-major", "semi-minor", "angle");
    for (const UavBound& b : r.uavs) {
      fmt::print("{:>4}  {:>22}  {:>9.3f}  {:>9.3f}  {}{:>10.3f}  {:>10.3f}  {:>8.1f}°{}\n", b.id,
                 vec_string(b.position), std::sqrt(b.covariance(0, 0)), std::sqrt(b.covariance(1, 1)),
                 three ? fmt::format("{:>9.3f}  ", std::sqrt(b.covariance(2, 2))) : "", b.ellipse.semi_major_m,
                 b.ellipse.semi_minor_m, b.ellipse.angle_deg, b.observable ? "" : "  UNOBSERVABLE");
    }
    fmt::print("RMSE = {:.4f} m\n", r.rmse_m);
    if (std::isfinite(heading))
      fmt::print("frame heading = {:.3g}° (1σ: the turn of UAVs 2…N about the user)\n", heading * 180.0 / std::numbers::pi);
    else
      fmt::print("frame heading: unbounded (the links leave some UAV free)\n");
    if (!r.unobservable.empty())
      fmt::print("unobservable UAVs {} (J floored at 1/sigma_max^2 in {} direction(s))\n", id_summary(r.unobservable),
                 r.floored_eigenvalues);
    if (r.skipped_links > 0) fmt::print("{} link(s) between coincident nodes carry no information\n", r.skipped_links);
}

}  // namespace

Command add_crlb_command(CLI::App& app) {
  auto args = std::make_shared<CrlbArgs>();
  CLI::App* cmd = app.add_subcommand(
      "crlb",
      "Anchor-free CRLB at the scenario's start positions: per-UAV covariance, error ellipse and RMSE "
      "(relative frame: user at the origin, UAV 1 on +x).");
  cmd->add_option("scenario", args->scenario, "scenario YAML file")->required();
  cmd->add_option("--model", args->model, "override sensing.model")->check(CLI::IsMember({"ranging", "bearing", "hybrid"}));
  cmd->add_option("--xi", args->xi, "override sensing.xi (model awareness of the ranging variance)")
      ->check(CLI::IsMember({0, 1}));
  cmd->add_option("--json", args->json, "also write the result as JSON to FILE ('-' for stdout, then no table)");
  cmd->add_option("--sigma-max", args->sigma_max, "σ_max [m]: a UAV whose bound exceeds it is unobservable")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--scale", args->scale, "ellipse confidence scale (1 = 1-sigma)")->check(CLI::PositiveNumber);
  cmd->add_option("--solver", args->solver,
                  "dense (eigenvalues of J below 1/sigma_max^2 floored), sparse (supernodal selected inverse; "
                  "only vanishing pivots floored) or automatic (sparse for large range-limited swarms)")
      ->check(CLI::IsMember({"automatic", "dense", "sparse"}));
  return [args]() -> int {
    Scenario s = load_scenario(args->scenario);
    if (!args->model.empty()) s.sensing.model = parse_sensing_model(args->model, "--model", "--model");
    if (args->xi) s.sensing.xi = *args->xi;
    check_reference(s, args->scenario);
    const SensorModel model = SensorModel::from(s.sensing);
    const Points world = s.with_user(s.start);
    const auto frame = relative_frame(world);
    if (!frame)
      throw InputError(args->scenario, "uavs.start",
                       "the relative frame is undefined: UAV 1 on the user (or, in 3-D, UAV 2 on the user–UAV 1 line)");
    const Points nodes = frame->to_relative(world);
    const auto links = links_within(world, s.obstacles, s.sensing.max_range_m);
    CrlbOptions options;
    options.sigma_max_m = args->sigma_max;
    options.confidence_scale = args->scale;
    options.solver = args->solver == "dense"    ? LinearSolver::dense
                     : args->solver == "sparse" ? LinearSolver::sparse
                                                : LinearSolver::automatic;
    const CrlbResult r = anchor_free_crlb(nodes, links, model, options);
    const double heading = heading_bound_rad(nodes, links, model, options);
    const nlohmann::json j = crlb_json(r, model, heading);
    if (args->json != "-") print_crlb(s, model, nodes, links, r, heading);
    if (args->json == "-") {
      std::cout << j.dump(2) << "\n";
    } else if (!args->json.empty()) {
      write_text(args->json, j.dump(2) + "\n");
    }
    return kSuccess;
  };
}

}  // namespace skein::cli
