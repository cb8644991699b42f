// `skein reproduce`: the paper's study (§IV) into one output directory, all or nothing.
//   fig4  error ellipses of paper-localization (N = 9) for ranging ξ=0, ranging ξ=1, bearing
//   fig5  RMSE against the number of UAVs, N = 3..20 on the 45 m circle
// Each figure is a CSV (the numbers) and a PNG (matplotlib, scripts/skein_plot.py);
// report.md states each result of the paper next to the number measured here.
#include <fmt/format.h>

#include <algorithm>
#include <iostream>
#include <memory>
#include <set>
#include <sstream>

#include "commands.h"
#include "output.h"
#include "skein/crlb.h"
#include "skein/frame.h"
#include "skein/scenario.h"

namespace fs = std::filesystem;

namespace skein::cli {
namespace {

const std::vector<std::string> kFigures = {"fig4", "fig5"};

struct ReproduceArgs {
  std::string out = "out";
  std::vector<std::string> only;
  bool no_plots = false;
};

/// One of the three localization cases of Figs. 4–5.
struct Variant {
  std::string column;
  std::string label;
  SensingModel model;
  int xi;
};

const std::vector<Variant> kVariants = {
    {"ranging_xi0", "Ranging-only, xi=0", SensingModel::ranging, 0},
    {"ranging_xi1", "Ranging-only, xi=1", SensingModel::ranging, 1},
    {"bearing", "Bearing-only", SensingModel::bearing, 1},
};

SensorModel variant_model(const Scenario& s, const Variant& v) {
  Sensing sensing = s.sensing;
  sensing.model = v.model;
  sensing.xi = v.xi;
  return SensorModel::from(sensing);
}

/// CRLB of the scenario's world at UAV positions `uavs` (D × N), in the relative frame.
CrlbResult bound(const Scenario& s, const Points& uavs, const SensorModel& model) {
  const Points world = s.with_user(uavs);
  const auto frame = relative_frame(world);
  if (!frame) throw std::runtime_error("relative frame undefined for the paper-localization geometry");
  return anchor_free_crlb(frame->to_relative(world), all_links(world, s.obstacles), model);
}

struct Fig4 {
  std::vector<CrlbResult> results;  // per variant
};

struct Fig5 {
  std::vector<int> n;
  std::vector<std::vector<double>> rmse;  // [variant][index of n]
};

Fig4 run_fig4(const Scenario& s, const fs::path& dir) {
  Fig4 f;
  std::string csv = "model,uav,x,y,semi_major_m,semi_minor_m,angle_deg\n";
  for (const Variant& v : kVariants) {
    f.results.push_back(bound(s, s.start, variant_model(s, v)));
    for (const UavBound& b : f.results.back().uavs)
      csv += fmt::format("{},{},{:.6f},{:.6f},{:.6f},{:.6f},{:.4f}\n", v.column, b.id, b.position[0], b.position[1],
                         b.ellipse.semi_major_m, b.ellipse.semi_minor_m, b.ellipse.angle_deg);
  }
  write_text(dir / "fig4_ellipses.csv", csv);
  return f;
}

Fig5 run_fig5(const Scenario& s, double radius, const fs::path& dir) {
  Fig5 f;
  f.rmse.resize(kVariants.size());
  std::string csv = "N";
  for (const Variant& v : kVariants) csv += "," + v.column;
  csv += "\n";
  for (int n = 3; n <= 20; ++n) {
    f.n.push_back(n);
    const Points uavs = circle_formation(s.user, radius, n);
    csv += fmt::format("{}", n);
    for (std::size_t k = 0; k < kVariants.size(); ++k) {
      const CrlbResult r = bound(s, uavs, variant_model(s, kVariants[k]));
      if (!r.unobservable.empty())
        throw std::runtime_error(fmt::format("fig5: N = {} {} has unobservable UAVs", n, kVariants[k].column));
      f.rmse[k].push_back(r.rmse_m);
      csv += fmt::format(",{:.6f}", r.rmse_m);
    }
    csv += "\n";
  }
  write_text(dir / "fig5_rmse_vs_n.csv", csv);
  return f;
}

const char* verdict(bool ok) { return ok ? "**reproduced**" : "**not reproduced**"; }

std::string report(const Scenario& s, const Fig4* f4, const Fig5* f5) {
  std::ostringstream md;
  md << "# skein reproduction report\n\n"
     << "Paper: A. Guerra, D. Dardari, P. M. Djurić, \"Joint Indoor Localization and Navigation of UAVs for "
        "Network Formation Control\". Every number below was computed by this run of `skein reproduce` from "
     << "`scenarios/" << s.name << ".yaml`" << " (σ_sh = " << s.sensing.ranging.sigma_sh_db
     << " dB, α = " << s.sensing.ranging.path_loss_exponent << ", σ0 = "
     << fmt::format("{:.4f}", ranging_sigma0(s.sensing.ranging, true)) << ", σ0_b = " << s.sensing.bearing.sigma_deg
     << "°, gaussian ranging law). The bounds follow DESIGN.md's errata, not the printed eq. (15)–(16).\n\n";
  md << "## §IV-A Infrastructure-less localization\n\n";
  md << "| claim of the paper | measured | verdict |\n|---|---|---|\n";
  if (f4) {
    const double r0 = f4->results[0].rmse_m, r1 = f4->results[1].rmse_m, rb = f4->results[2].rmse_m;
    md << fmt::format("| Fig. 4: model awareness shrinks the ellipses (ξ=1 better than ξ=0), N = {} | RMSE ξ=0: {:.3f} m, "
                      "ξ=1: {:.3f} m ({:.1f} % lower); bearing: {:.3f} m | {} |\n",
                      s.uav_count(), r0, r1, 100.0 * (1.0 - r1 / r0), rb, verdict(r1 < r0));
    int smaller = 0, total = 0;
    for (std::size_t k = 0; k < f4->results[0].uavs.size(); ++k, ++total)
      smaller += f4->results[1].uavs[k].ellipse.semi_major_m < f4->results[0].uavs[k].ellipse.semi_major_m;
    md << fmt::format("| Fig. 4: every UAV's ellipse is smaller with ξ=1 | semi-major axis smaller for {} of {} UAVs | {} |\n",
                      smaller, total, verdict(smaller == total));
  }
  if (f5) {
    bool aware_everywhere = true;
    for (std::size_t i = 0; i < f5->n.size(); ++i) aware_everywhere = aware_everywhere && f5->rmse[1][i] < f5->rmse[0][i];
    md << fmt::format("| Fig. 5: ξ=1 below ξ=0 for every N | {} for N = {}..{} | {} |\n",
                      aware_everywhere ? "holds" : "fails", f5->n.front(), f5->n.back(), verdict(aware_everywhere));
    for (std::size_t k = 0; k < kVariants.size(); ++k) {
      int increases = 0;
      for (std::size_t i = 1; i < f5->n.size(); ++i) increases += f5->rmse[k][i] > f5->rmse[k][i - 1];
      const bool falls = f5->rmse[k].back() < f5->rmse[k].front();
      md << fmt::format("| Fig. 5: RMSE falls as N grows ({}) | {:.3f} m at N = {} → {:.3f} m at N = {}; {} increase(s) "
                        "between consecutive N | {} |\n",
                        kVariants[k].label, f5->rmse[k].front(), f5->n.front(), f5->rmse[k].back(), f5->n.back(),
                        increases, verdict(falls && increases == 0));
    }
    md << "\n### Fig. 5 data (RMSE [m])\n\n| N |";
    for (const Variant& v : kVariants) md << " " << v.label << " |";
    md << "\n|---|---|---|---|\n";
    for (std::size_t i = 0; i < f5->n.size(); ++i) {
      md << "| " << f5->n[i] << " |";
      for (std::size_t k = 0; k < kVariants.size(); ++k) md << fmt::format(" {:.4f} |", f5->rmse[k][i]);
      md << "\n";
    }
  }
  if (f4) {
    md << "\n### Fig. 4 data (1-σ ellipses, N = " << s.uav_count() << ")\n\n"
       << "| UAV | position [m] |";
    for (const Variant& v : kVariants) md << " " << v.label << ": a / b [m], angle |";
    md << "\n|---|---|---|---|---|\n";
    for (std::size_t u = 0; u < f4->results[0].uavs.size(); ++u) {
      const UavBound& b0 = f4->results[0].uavs[u];
      md << fmt::format("| {} | ({:.1f}, {:.1f}) |", b0.id, b0.position[0], b0.position[1]);
      for (const CrlbResult& r : f4->results) {
        const ErrorEllipse& e = r.uavs[u].ellipse;
        md << fmt::format(" {:.2f} / {:.2f}, {:.1f}° |", e.semi_major_m, e.semi_minor_m, e.angle_deg);
      }
      md << "\n";
    }
  }
  return md.str();
}

}  // namespace

Command add_reproduce_command(CLI::App& app) {
  auto args = std::make_shared<ReproduceArgs>();
  CLI::App* cmd = app.add_subcommand("reproduce",
                                     "Reproduce the paper's study: CSVs, figures (PNG) and report.md into one "
                                     "directory, all of it or nothing.");
  cmd->add_option("--out", args->out, "output directory")->capture_default_str();
  cmd->add_option("--only", args->only, "comma-separated subset of: fig4, fig5")
      ->delimiter(',')
      ->check(CLI::IsMember(kFigures));
  cmd->add_flag("--no-plots", args->no_plots, "write the CSVs and report.md but no PNG (no matplotlib needed)");
  return [args]() -> int {
    const std::set<std::string> only(args->only.begin(), args->only.end());
    auto wanted = [&](const std::string& f) { return only.empty() || only.count(f) > 0; };
    const fs::path scenario_file = scenario_dir() / "paper-localization.yaml";
    const Scenario s = load_scenario(scenario_file);
    const double radius = s.start.col(0).norm();
    write_all_or_nothing(args->out, [&](const fs::path& dir) {
      std::unique_ptr<Fig4> f4;
      std::unique_ptr<Fig5> f5;
      if (wanted("fig4")) {
        f4 = std::make_unique<Fig4>(run_fig4(s, dir));
        if (!args->no_plots)
          run_plot("fig4", {(dir / "fig4_ellipses.csv").string(), (dir / "fig4_ellipses.png").string(), "--known",
                            fmt::format("{},{};{},{}", s.user[0], s.user[1], s.start(0, 0), s.start(1, 0))});
        std::cerr << "fig4: done\n";
      }
      if (wanted("fig5")) {
        f5 = std::make_unique<Fig5>(run_fig5(s, radius, dir));
        if (!args->no_plots)
          run_plot("fig5", {(dir / "fig5_rmse_vs_n.csv").string(), (dir / "fig5_rmse_vs_n.png").string()});
        std::cerr << "fig5: done\n";
      }
      write_text(dir / "report.md", report(s, f4.get(), f5.get()));
    });
    std::cout << "skein reproduce: wrote " << fs::absolute(args->out).lexically_normal().string() << "\n";
    return kSuccess;
  };
}

}  // namespace skein::cli
