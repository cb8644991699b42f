// `skein reproduce`: the paper's study (§IV) into one output directory, all or nothing.
//   fig4  error ellipses of paper-localization (N = 9) for ranging ξ=0, ranging ξ=1, bearing
//   fig5  RMSE against the number of UAVs, N = 3..20 on the 45 m circle
//   fig6  trajectories of trial 0 (ranging/bearing × LOS/NLOS), `paper` policy
//   fig7  RMSE⁽ᵏ⁾ over time for the same four cases, N_MC = 100, and the safety metrics of
//         both policies on both formation scenarios
//   estimators (beyond the paper) the paper's model, the ML localizer and the EKF in the loop:
//         fig7_estimators.csv/.png, fig7_estimation_error.csv, fig7_pcrlb.csv
//   fig8  RMSE⁽ᵏ⁾ for σ_sh ∈ {0.5, …, 5.5} dB (ranging) and σ0_b ∈ {5, 10, 20, 30}° (bearing)
// Each figure is a CSV (the numbers) and a PNG (matplotlib, scripts/skein_plot.py);
// report.md states each result of the paper next to the number measured here.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <iostream>
#include <memory>
#include <set>
#include <sstream>

#include "commands.h"
#include "output.h"
#include "skein/bounds/crlb.h"
#include "skein/core/frame.h"
#include "skein/io/scenario.h"
#include "skein/sim/reference.h"
#include "skein/sim/simulator.h"

namespace fs = std::filesystem;

namespace skein::cli {
namespace {

const std::vector<std::string> kFigures = {"fig4", "fig5", "fig6", "fig7", "fig8", "estimators"};

struct ReproduceArgs {
  std::string out = "out";
  std::vector<std::string> only;
  bool no_plots = false;
  int trials = 0;  // 0: the scenarios' N_MC (100)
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
  return anchor_free_crlb(frame->to_relative(world), links_within(world, s.obstacles, s.sensing.max_range_m), model);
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



// ---------------------------------------------------------------------------------------
// §IV-B: formation control (Figs. 6–8).

/// One closed-loop case of Figs. 6–8.
struct NavCase {
  std::string column;  // e.g. ranging_los
  std::string label;   // e.g. Ranging-only, LOS
  Scenario scenario;
  SimulationResult result;
};

/// The paper's set-up: its estimation model and no actuation error (the paper has none).
Scenario nav_variant(const Scenario& base, SensingModel model, ControlPolicy policy) {
  Scenario s = base;
  s.sensing.model = model;
  s.control.policy = policy;
  s.control.actuation_noise_m = 0.0;
  s.simulation.estimator = EstimatorKind::paper;
  return s;
}

SimulationResult run_nav(const Scenario& s, const std::string& label) {
  SimulationOptions opt;
  opt.progress = progress_bar(label);
  return simulate(s, opt);
}

/// Mean of the RMSE over the last `window` steps: the settled error, less noisy than k = K.
double settled(const std::vector<double>& rmse, std::size_t window = 100) {
  const std::size_t w = std::min(window, rmse.size());
  double acc = 0.0;
  for (std::size_t k = rmse.size() - w; k < rmse.size(); ++k) acc += rmse[k];
  return acc / static_cast<double>(w);
}

struct Nav {
  std::vector<NavCase> cases;    // ranging_los, bearing_los, ranging_nlos, bearing_nlos (paper policy)
  std::vector<NavCase> guarded;  // the same four with the guarded policy
};

Nav run_fig67(const Scenario& los, const Scenario& nlos) {
  Nav nav;
  for (ControlPolicy policy : {ControlPolicy::paper, ControlPolicy::guarded}) {
    for (const Scenario* base : {&los, &nlos}) {
      for (SensingModel m : {SensingModel::ranging, SensingModel::bearing}) {
        NavCase c;
        const bool is_los = base == &los;
        c.column = fmt::format("{}_{}", to_string(m), is_los ? "los" : "nlos");
        c.label = fmt::format("{}-only, {}", m == SensingModel::ranging ? "Ranging" : "Bearing", is_los ? "LOS" : "NLOS");
        c.scenario = nav_variant(*base, m, policy);
        c.result = run_nav(c.scenario, fmt::format("{} {}", c.column, to_string(policy)));
        (policy == ControlPolicy::paper ? nav.cases : nav.guarded).push_back(std::move(c));
      }
    }
  }
  // Paper order: ranging LOS, bearing LOS, ranging NLOS, bearing NLOS (already so).
  return nav;
}

void write_fig67(const Nav& nav, const fs::path& dir, bool fig6, bool fig7, bool plots) {
  if (fig7) {
    std::string csv = "k";
    for (const NavCase& c : nav.cases) csv += "," + c.column;
    csv += "\n";
    for (std::size_t k = 0; k < nav.cases[0].result.rmse_m.size(); ++k) {
      csv += fmt::format("{}", k);
      for (const NavCase& c : nav.cases) csv += fmt::format(",{:.6f}", c.result.rmse_m[k]);
      csv += "\n";
    }
    write_text(dir / "fig7_rmse_vs_time.csv", csv);
    if (plots) run_plot("fig7", {(dir / "fig7_rmse_vs_time.csv").string(), (dir / "fig7_rmse_vs_time.png").string()});
  }
  if (fig6) {
    std::vector<std::string> args = {(dir / "fig6_trajectories.png").string()};
    for (const NavCase& c : nav.cases) {
      const fs::path csv = dir / fmt::format("fig6_{}.csv", c.column);
      write_text(csv, trajectory_csv(c.result.trajectory));
      args.insert(args.end(), {"--panel", c.label, csv.string(), obstacles_arg(c.scenario.obstacles)});
    }
    const Scenario& s = nav.cases[0].scenario;
    args.insert(args.end(), {"--user", fmt::format("{},{}", s.user[0], s.user[1]), "--targets",
                             points_arg(nav.cases[0].result.targets_world)});
    if (plots) run_plot("fig6", args);
  }
}

struct Fig8 {
  std::vector<double> sigma_sh, sigma_b;
  std::vector<SimulationResult> ranging_los, ranging_nlos, bearing_los, bearing_nlos;
};

Fig8 run_fig8(const Scenario& los, const Scenario& nlos, const fs::path& dir, bool plots) {
  Fig8 f;
  f.sigma_sh = {0.5, 1.5, 2.5, 3.5, 4.5, 5.5};
  f.sigma_b = {5, 10, 20, 30};
  for (double sh : f.sigma_sh) {
    for (const Scenario* base : {&los, &nlos}) {
      Scenario s = nav_variant(*base, SensingModel::ranging, ControlPolicy::paper);
      s.sensing.ranging.sigma_sh_db = sh;
      const std::string label = fmt::format("fig8 ranging {} {:g} dB", base == &los ? "LOS" : "NLOS", sh);
      (base == &los ? f.ranging_los : f.ranging_nlos).push_back(run_nav(s, label));
    }
  }
  for (double sb : f.sigma_b) {
    for (const Scenario* base : {&los, &nlos}) {
      Scenario s = nav_variant(*base, SensingModel::bearing, ControlPolicy::paper);
      s.sensing.bearing.sigma_deg = sb;
      const std::string label = fmt::format("fig8 bearing {} {:g} deg", base == &los ? "LOS" : "NLOS", sb);
      (base == &los ? f.bearing_los : f.bearing_nlos).push_back(run_nav(s, label));
    }
  }
  auto table = [](const std::vector<double>& sig, const std::vector<SimulationResult>& l,
                  const std::vector<SimulationResult>& n) {
    std::string csv = "k";
    for (double v : sig) csv += fmt::format(",los_{:g},nlos_{:g}", v, v);
    csv += "\n";
    for (std::size_t k = 0; k < l[0].rmse_m.size(); ++k) {
      csv += fmt::format("{}", k);
      for (std::size_t i = 0; i < sig.size(); ++i) csv += fmt::format(",{:.6f},{:.6f}", l[i].rmse_m[k], n[i].rmse_m[k]);
      csv += "\n";
    }
    return csv;
  };
  write_text(dir / "fig8_ranging.csv", table(f.sigma_sh, f.ranging_los, f.ranging_nlos));
  write_text(dir / "fig8_bearing.csv", table(f.sigma_b, f.bearing_los, f.bearing_nlos));
  if (plots)
    run_plot("fig8", {(dir / "fig8_ranging.csv").string(), (dir / "fig8_bearing.csv").string(),
                      (dir / "fig8_sensor_accuracy.png").string()});
  return f;
}

// ---------------------------------------------------------------------------------------
// Beyond the paper: real estimators in the loop (fig7_estimators).

struct EstimatorRuns {
  std::vector<std::string> cases;                     // ranging_los, bearing_los, ranging_nlos, bearing_nlos
  std::vector<std::vector<SimulationResult>> result;  // [case][paper, ml, ekf, smoother]
  double sigma_a = 0.0;
  ControlPolicy policy = ControlPolicy::guarded;
};

const std::vector<std::pair<EstimatorKind, std::string>> kEstimators = {
    {EstimatorKind::paper, "paper"}, {EstimatorKind::ml, "ml"}, {EstimatorKind::ekf, "ekf"},
    {EstimatorKind::smoother, "smoother"}};
constexpr std::size_t kEkf = 2, kSmoother = 3;  // their rows in kEstimators

EstimatorRuns run_estimators(const Scenario& los, const Scenario& nlos, const fs::path& dir, bool plots) {
  EstimatorRuns runs;
  runs.sigma_a = los.control.actuation_noise_m;
  runs.policy = los.control.policy;
  for (const Scenario* base : {&los, &nlos}) {
    for (SensingModel m : {SensingModel::ranging, SensingModel::bearing}) {
      const std::string c = fmt::format("{}_{}", to_string(m), base == &los ? "los" : "nlos");
      runs.cases.push_back(c);
      runs.result.emplace_back();
      for (const auto& [kind, name] : kEstimators) {
        Scenario s = *base;  // the scenario's own control (guarded, σ_a) for every estimator
        s.sensing.model = m;
        s.simulation.estimator = kind;
        runs.result.back().push_back(run_nav(s, fmt::format("estimators {} {}", c, name)));
      }
    }
  }
  auto table = [&](auto value) {
    std::string csv = "k";
    for (const std::string& c : runs.cases)
      for (const auto& e : kEstimators) csv += fmt::format(",{}_{}", e.second, c);
    csv += "\n";
    const std::size_t steps = runs.result[0][0].rmse_m.size();
    for (std::size_t k = 0; k < steps; ++k) {
      csv += fmt::format("{}", k);
      for (const auto& per_case : runs.result)
        for (const SimulationResult& r : per_case) csv += fmt::format(",{:.6f}", value(r, k));
      csv += "\n";
    }
    return csv;
  };
  write_text(dir / "fig7_estimators.csv", table([](const SimulationResult& r, std::size_t k) { return r.rmse_m[k]; }));
  write_text(dir / "fig7_estimation_error.csv",
             table([](const SimulationResult& r, std::size_t k) { return r.estimation_rmse_m[k]; }));
  // Each tracker's posterior CRLB on its own flight (the truth differs where the estimates steer it).
  std::string bound = "k";
  for (const std::string& c : runs.cases) bound += ",pcrlb_ekf_" + c + ",pcrlb_smoother_" + c;
  bound += "\n";
  for (std::size_t k = 0; k < runs.result[0][kEkf].bound_rmse_m.size(); ++k) {
    bound += fmt::format("{}", k);
    for (const auto& per_case : runs.result)
      bound += fmt::format(",{:.6f},{:.6f}", per_case[kEkf].bound_rmse_m[k], per_case[kSmoother].bound_rmse_m[k]);
    bound += "\n";
  }
  write_text(dir / "fig7_pcrlb.csv", bound);
  if (plots)
    run_plot("estimators", {(dir / "fig7_estimators.csv").string(), (dir / "fig7_estimation_error.csv").string(),
                            (dir / "fig7_pcrlb.csv").string(), (dir / "fig7_estimators.png").string()});
  return runs;
}

void report_estimators(std::ostringstream& md, const EstimatorRuns& e) {
  const SimulationResult& any = e.result[0][0];
  md << fmt::format("\n## Beyond the paper: real estimators in the loop (N_MC = {}, K = {}, `{}` policy, "
                    "actuation error σ_a = {:g} m per step)\n\n",
                    any.trials, any.steps, to_string(e.policy), e.sigma_a)
     << "`paper` is the paper's estimation model (θ̂ = θ + ω, ω ~ N(0, κ)); `ml` the snapshot maximum-likelihood "
        "localizer on each step's measurements; `ekf` the iterated EKF that also uses the commands; `smoother` the "
        "fixed-lag smoother over the last epochs. Formation RMSE is eq. (22) at k = K; estimation RMSE "
        "√(mean ‖θ̂ − θ‖²/N_u) at k = K, beside each tracker's posterior CRLB; \"worst ÷ PCRLB\" the largest ratio "
        "of the estimation RMSE to its bound over all k. The paper has no such claim: these are measurements, not "
        "verdicts.\n\n"
     << "| case | formation RMSE paper / ml / ekf / smoother [m] | estimation RMSE paper / ml / ekf / smoother [m] | "
        "PCRLB ekf / smoother [m] | worst ÷ PCRLB ekf / smoother | violations (d_S, d_O) paper / ml / ekf / smoother "
        "|\n|---|---|---|---|---|---|\n";
  auto worst = [](const SimulationResult& x) {
    double w = 0.0;
    for (std::size_t k = 0; k < x.bound_rmse_m.size(); ++k)
      if (x.bound_rmse_m[k] > 0.0) w = std::max(w, x.estimation_rmse_m[k] / x.bound_rmse_m[k]);
    return w;
  };
  auto last_bound = [](const SimulationResult& x) { return x.bound_rmse_m.empty() ? 0.0 : x.bound_rmse_m.back(); };
  auto viol = [](const SimulationResult& x) { return fmt::format("{}, {}", x.separation_violations, x.clearance_violations); };
  for (std::size_t c = 0; c < e.cases.size(); ++c) {
    const auto& r = e.result[c];
    md << fmt::format("| {} | {:.3f} / {:.3f} / {:.3f} / {:.3f} | {:.3f} / {:.3f} / {:.3f} / {:.3f} | {:.3f} / {:.3f} | "
                      "{:.2f} / {:.2f} | {} / {} / {} / {} |\n",
                      e.cases[c], r[0].final_rmse_m, r[1].final_rmse_m, r[kEkf].final_rmse_m, r[kSmoother].final_rmse_m,
                      r[0].estimation_rmse_m.back(), r[1].estimation_rmse_m.back(), r[kEkf].estimation_rmse_m.back(),
                      r[kSmoother].estimation_rmse_m.back(), last_bound(r[kEkf]), last_bound(r[kSmoother]),
                      worst(r[kEkf]), worst(r[kSmoother]), viol(r[0]), viol(r[1]), viol(r[kEkf]), viol(r[kSmoother]));
  }
}

/// How many times a sequence fails to increase (0 = non-decreasing).
int inversions(const std::vector<double>& v) {
  int n = 0;
  for (std::size_t i = 1; i < v.size(); ++i) n += v[i] < v[i - 1];
  return n;
}

void report_nav(std::ostringstream& md, const Nav* nav, const Fig8* f8) {
  const SimulationResult& any = nav ? nav->cases[0].result : f8->ranging_los[0];
  md << fmt::format("\n## §IV-B Network formation (closed loop, `paper` policy, N = 9, N_MC = {}, K = {})\n\n",
                    any.trials, any.steps)
     << "The estimates come from the paper's model (`estimator: crlb`: θ̂ = θ + ω, ω ~ N(0, κ(θ̂⁽ᵏ⁻¹⁾))). "
        "\"Settled\" is the mean RMSE⁽ᵏ⁾ over the last 100 steps, less noisy than the single value at k = K.\n\n"
     << "| claim of the paper | measured | verdict |\n|---|---|---|\n";
  if (nav) {
    bool all_below = true;
    std::string finals;
    for (const NavCase& c : nav->cases) {
      all_below = all_below && c.result.final_rmse_m < 2.0;
      finals += fmt::format("{}{}: {:.3f} m", finals.empty() ? "" : "; ", c.label, c.result.final_rmse_m);
    }
    md << fmt::format("| Fig. 7: at the last time instant the UAVs reach the formation with an average error below 2 m | "
                      "RMSE⁽ᴷ⁾ {} | {} |\n",
                      finals, verdict(all_below));
    const double rl = settled(nav->cases[0].result.rmse_m), bl = settled(nav->cases[1].result.rmse_m);
    const double rn = settled(nav->cases[2].result.rmse_m), bn = settled(nav->cases[3].result.rmse_m);
    md << fmt::format("| Fig. 7: NLOS decreases the performance | settled RMSE ranging {:.3f} → {:.3f} m, bearing "
                      "{:.3f} → {:.3f} m (LOS → NLOS) | {} |\n",
                      rl, rn, bl, bn, verdict(rn > rl && bn > bl));
    md << fmt::format("| Fig. 7: … especially for bearing | NLOS/LOS ratio: ranging {:.3f}, bearing {:.3f} | {} |\n",
                      rn / rl, bn / bl, verdict(bn / bl > rn / rl));
  }
  if (f8) {
    auto settled_all = [](const std::vector<SimulationResult>& rs) {
      std::vector<double> v;
      for (const auto& r : rs) v.push_back(settled(r.rmse_m));
      return v;
    };
    auto list = [](const std::vector<double>& sig, const std::vector<double>& v, const char* unit) {
      std::string s;
      for (std::size_t i = 0; i < v.size(); ++i) s += fmt::format("{}{:g}{}: {:.3f}", i ? ", " : "", sig[i], unit, v[i]);
      return s;
    };
    for (int los = 1; los >= 0; --los) {
      const auto r = settled_all(los ? f8->ranging_los : f8->ranging_nlos);
      md << fmt::format("| Fig. 8: RMSE grows with σ_sh (ranging, {}) | settled RMSE [m] {} ; {} decrease(s) | {} |\n",
                        los ? "LOS" : "NLOS", list(f8->sigma_sh, r, " dB"), inversions(r), verdict(inversions(r) == 0));
    }
    for (int los = 1; los >= 0; --los) {
      const auto b = settled_all(los ? f8->bearing_los : f8->bearing_nlos);
      md << fmt::format("| Fig. 8: RMSE grows with σ0_b (bearing, {}) | settled RMSE [m] {} ; {} decrease(s) | {} |\n",
                        los ? "LOS" : "NLOS", list(f8->sigma_b, b, "°"), inversions(b), verdict(inversions(b) == 0));
    }
  }
  if (nav) {
    md << fmt::format("\n### Safety of the two control policies (same runs, N_MC = {}, K = {})\n\n", any.trials,
                      any.steps)
       << "`paper` is the printed law (reactive: constraints act once violated); `guarded` is skein's default "
          "(look-ahead, Rosen's rule, deadlock slide). d_S = 0.5 m, d_O = 5 m.\n\n"
       << "| case | policy | final RMSE [m] | min separation [m] | steps with d < d_S | min clearance [m] | "
          "steps with clearance < d_O | unobservable steps | trials not converged (> 5 m) |\n"
       << "|---|---|---|---|---|---|---|---|---|\n";
    for (const auto* group : {&nav->cases, &nav->guarded}) {
      for (const NavCase& c : *group) {
        const SimulationResult& r = c.result;
        md << fmt::format("| {} | {} | {:.3f} | {:.3f} | {} | {} | {} | {} | {} |\n", c.label,
                          to_string(c.scenario.control.policy), r.final_rmse_m, r.min_separation_m,
                          r.separation_violations,
                          std::isfinite(r.min_clearance_m) ? fmt::format("{:.3f}", r.min_clearance_m) : "— (none)",
                          std::isfinite(r.min_clearance_m) ? fmt::format("{}", r.clearance_violations) : "—",
                          r.unobservable_steps, r.not_converged_trials);
      }
    }
  }
}

std::string report(const Scenario& s, const Fig4* f4, const Fig5* f5, const Nav* nav, const Fig8* f8,
                   const EstimatorRuns* est) {
  std::ostringstream md;
  md << "# skein reproduction report\n\n"
     << "Paper: A. Guerra, D. Dardari, P. M. Djurić, \"Joint Indoor Localization and Navigation of UAVs for "
        "Network Formation Control\". Every number below was computed by this run of `skein reproduce` from "
     << "`scenarios/" << s.name << ".yaml`" << " (σ_sh = " << s.sensing.ranging.sigma_sh_db
     << " dB, α = " << s.sensing.ranging.path_loss_exponent << ", σ0 = "
     << fmt::format("{:.4f}", ranging_sigma0(s.sensing.ranging, true)) << ", σ0_b = " << s.sensing.bearing.sigma_deg
     << "°, gaussian ranging law). The bounds follow the errata of the print (docs/model.md), not the printed eq. (15)–(16).\n\n";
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
  if (nav || f8) report_nav(md, nav, f8);
  if (est) report_estimators(md, *est);
  return md.str();
}

}  // namespace

Command add_reproduce_command(CLI::App& app) {
  auto args = std::make_shared<ReproduceArgs>();
  CLI::App* cmd = app.add_subcommand("reproduce",
                                     "Reproduce the paper's study: CSVs, figures (PNG) and report.md into one "
                                     "directory, all of it or nothing.");
  cmd->add_option("--out", args->out, "output directory")->capture_default_str();
  cmd->add_option("--only", args->only, "comma-separated subset of: fig4, fig5, fig6, fig7, fig8, estimators")
      ->delimiter(',')
      ->check(CLI::IsMember(kFigures));
  cmd->add_flag("--no-plots", args->no_plots, "write the CSVs and report.md but no PNG (no matplotlib needed)");
  cmd->add_option("--trials", args->trials,
                  "Monte Carlo trials of Figs. 6–8 (default: the scenarios' N_MC = 100; fewer for a quick look)")
      ->check(CLI::PositiveNumber);
  return [args]() -> int {
    const std::set<std::string> only(args->only.begin(), args->only.end());
    auto wanted = [&](const std::string& f) { return only.empty() || only.count(f) > 0; };
    const fs::path scenario_file = scenario_dir() / "paper-localization.yaml";
    Scenario s = load_scenario(scenario_file);
    resolve_reference(s, scenario_file.string());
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
      std::unique_ptr<Nav> nav;
      std::unique_ptr<Fig8> f8;
      std::unique_ptr<EstimatorRuns> est;
      if (wanted("fig6") || wanted("fig7") || wanted("fig8") || wanted("estimators")) {
        Scenario los = load_scenario(scenario_dir() / "paper-formation-los.yaml");
        Scenario nlos = load_scenario(scenario_dir() / "paper-formation-nlos.yaml");
        resolve_reference(los, "paper-formation-los.yaml");
        resolve_reference(nlos, "paper-formation-nlos.yaml");
        if (args->trials > 0) los.simulation.trials = nlos.simulation.trials = args->trials;
        if (wanted("fig6") || wanted("fig7")) {
          nav = std::make_unique<Nav>(run_fig67(los, nlos));
          write_fig67(*nav, dir, wanted("fig6"), wanted("fig7"), !args->no_plots);
          std::cerr << "fig6/fig7: done\n";
        }
        if (wanted("fig8")) {
          f8 = std::make_unique<Fig8>(run_fig8(los, nlos, dir, !args->no_plots));
          std::cerr << "fig8: done\n";
        }
        if (wanted("estimators")) {
          est = std::make_unique<EstimatorRuns>(run_estimators(los, nlos, dir, !args->no_plots));
          std::cerr << "estimators: done\n";
        }
      }
      write_text(dir / "report.md", report(s, f4.get(), f5.get(), nav.get(), f8.get(), est.get()));
    });
    std::cout << "skein reproduce: wrote " << fs::absolute(args->out).lexically_normal().string() << "\n";
    return kSuccess;
  };
}

}  // namespace skein::cli
