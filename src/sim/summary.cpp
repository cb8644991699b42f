// summary.json of a simulation (sim/simulator.h).
#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "skein/sim/simulator.h"

namespace skein {

std::string simulation_summary_json(const Scenario& s, const SimulationResult& r) {
  nlohmann::json j;
  j["scenario"] = s.name;
  j["model"] = to_string(s.sensing.model);
  j["policy"] = to_string(s.control.policy);
  j["estimator"] = to_string(s.simulation.estimator);
  j["seed"] = s.simulation.seed;
  j["trials"] = r.trials;
  j["steps"] = r.steps;
  j["threads"] = r.threads;
  j["seconds"] = r.seconds;
  j["final_rmse_m"] = r.final_rmse_m;
  j["rmse_m"] = r.rmse_m;
  j["estimation_rmse_m"] = r.estimation_rmse_m;
  j["final_estimation_rmse_m"] = r.estimation_rmse_m.empty() ? 0.0 : r.estimation_rmse_m.back();
  if (!r.bound_rmse_m.empty()) j["pcrlb_rmse_m"] = r.bound_rmse_m;
  if (!r.nees.empty()) {
    j["nees"] = r.nees;
    j["nees_dof"] = r.nees_dof;
  }
  j["actuation_noise_m"] = s.control.actuation_noise_m;
  j["min_separation_m"] = r.min_separation_m;
  j["separation_violations"] = r.separation_violations;
  // No obstacles: no clearance to speak of (null rather than infinity).
  if (std::isfinite(r.min_clearance_m))
    j["min_clearance_m"] = r.min_clearance_m;
  else
    j["min_clearance_m"] = nullptr;
  j["clearance_violations"] = r.clearance_violations;
  j["unobservable_steps"] = r.unobservable_steps;
  j["not_converged_trials"] = r.not_converged_trials;
  j["not_converged_uavs"] = r.not_converged_uavs;
  j["control"] = {{"activated", r.control.activated},
                  {"projected", r.control.projected},
                  {"slides", r.control.slides},
                  {"stopped", r.control.stopped}};
  return j.dump(2);
}

}  // namespace skein
