// Sweeps (io/sweep.h, sim/sweep.h): the plan of a sweep file, one trial as the bytes of its
// record (the unit of work a Dask worker runs: python/skein/sweeps.py), the in-order reducer,
// the local run and the tables.
#include <pybind11/functional.h>
#include <pybind11/stl/filesystem.h>

#include <string>

#include "bindings.h"
#include "skein/io/sweep.h"
#include "skein/sim/reference.h"
#include "skein/sim/sweep.h"

namespace skein::python {

namespace {

std::vector<Scenario> scenarios_of(const SweepPlan& plan, const std::optional<int>& trials) {
  std::vector<Scenario> out = sweep_scenarios(plan);
  if (trials) {
    if (*trials < 1) throw py::value_error("trials must be ≥ 1");
    for (Scenario& s : out) s.simulation.trials = *trials;
  }
  return out;
}

py::list wrap_results(const std::vector<Scenario>& scenarios, std::vector<SimulationResult> results) {
  py::list out;
  for (std::size_t c = 0; c < results.size(); ++c) out.append(make_simulation(scenarios[c], std::move(results[c])));
  return out;
}

std::vector<SimulationResult> unwrap_results(const py::list& results) {
  std::vector<SimulationResult> out;
  for (const py::handle& r : results) out.push_back(r.cast<const Simulation&>().result);
  return out;
}

}  // namespace

void bind_sweep(py::module_& m) {
  py::class_<SweepConfiguration>(m, "SweepConfiguration", "One configuration of a sweep (io/sweep.h).")
      .def_readonly("index", &SweepConfiguration::index, "0, 1, … in the order of the file.")
      .def_readonly("values", &SweepConfiguration::values,
                    "Per SweepPlan.keys, the value as written in the file ('' where this grid does not sweep it).")
      .def_readonly("scenario_yaml", &SweepConfiguration::scenario_yaml, "The configuration's whole scenario document.")
      .def_readonly("source", &SweepConfiguration::source, "Names it in errors: 'FILE: configuration I (key=value, …)'.")
      .def_readonly("scenario_name", &SweepConfiguration::scenario_name, "Its scenario's `name`.")
      .def(
          "scenario",
          [](const SweepConfiguration& c) {
            Scenario s = configuration_scenario(c);
            resolve_reference(s, c.source);
            return s;
          },
          "The configuration's Scenario (validated; uavs.reference: auto resolved).");
  py::class_<SweepPlan>(m, "SweepPlan", "A sweep file's configurations (io/sweep.h; docs/sweeps.md).")
      .def_readonly("name", &SweepPlan::name, "`name` (default: the file's stem).")
      .def_readonly("file", &SweepPlan::file, "The sweep file, as given.")
      .def_readonly("keys", &SweepPlan::keys, "The swept key paths, in order of first appearance.")
      .def_readonly("configurations", &SweepPlan::configurations, "The configurations, in order.");
  m.def("load_sweep", &load_sweep, py::arg("file"),
        "Reads a sweep file and checks every configuration's scenario (InputError naming the file, the "
        "configuration and the key).");
  m.def("sweep_scenarios", &scenarios_of, py::arg("plan"), py::arg("trials") = py::none(),
        "The scenarios of the plan's configurations, with `trials` (if given) as every one's trial count.");
  m.def(
      "run_trial_record",
      [](const std::string& scenario_yaml, const std::string& source, int trial, double convergence_m) {
        Scenario s = parse_scenario(scenario_yaml, source);
        resolve_reference(s, source);
        SimulationOptions o;
        o.convergence_m = convergence_m;
        std::string bytes;
        {
          py::gil_scoped_release release;
          bytes = encode_trial_record(run_trial(s, trial, o));
        }
        return py::bytes(bytes);
      },
      py::arg("scenario_yaml"), py::arg("source"), py::arg("trial"), py::arg("convergence_m") = 5.0,
      "Flies trial `trial` of the scenario document and returns its record as bytes (sim/sweep.h): the unit of "
      "work of a sweep, a pure function of its arguments. The GIL is released while it runs.");
  py::class_<SweepReducer>(m, "SweepReducer",
                           "Merges (configuration, trial) records arriving in any order, in trial order per "
                           "configuration: the result is the same however the trials were distributed.")
      .def(py::init<const std::vector<Scenario>&>(), py::arg("scenarios"))
      .def(
          "add", [](SweepReducer& r, int configuration, const py::bytes& record) {
            r.add(configuration, decode_trial_record(std::string(record)));
          },
          py::arg("configuration"), py::arg("record"),
          "Adds the bytes of a record (run_trial_record); ValueError for a duplicate or an unknown one.")
      .def_property_readonly("merged", &SweepReducer::merged, "Trials merged so far.")
      .def_property_readonly("total", &SweepReducer::total, "Trials of the whole sweep.")
      .def(
          "finish",
          [](SweepReducer& r, const std::vector<Scenario>& scenarios) { return wrap_results(scenarios, r.finish()); },
          py::arg("scenarios"), "The SimulationResult of every configuration (RuntimeError unless all trials arrived).");
  m.def(
      "run_sweep_local",
      [](const std::vector<Scenario>& scenarios, int threads, double convergence_m, const py::object& progress) {
        SweepOptions o;
        o.threads = threads;
        o.convergence_m = convergence_m;
        if (!progress.is_none())
          o.progress = [progress](long done, long total) {
            py::gil_scoped_acquire gil;
            progress(done, total);
          };
        SweepResult r;
        {
          py::gil_scoped_release release;
          r = run_sweep(scenarios, o);
        }
        return py::make_tuple(wrap_results(scenarios, std::move(r.results)), r.workers);
      },
      py::arg("scenarios"), py::arg("threads") = 0, py::arg("convergence_m") = 5.0, py::arg("progress") = py::none(),
      "Every trial of every scenario on this machine's threads: (results, threads used).");
  m.def(
      "sweep_tables",
      [](const SweepPlan& plan, const py::list& results) {
        const std::vector<SimulationResult> r = unwrap_results(results);
        return py::make_tuple(sweep_steps_csv(plan, r), sweep_summary_csv(plan, r));
      },
      py::arg("plan"), py::arg("results"),
      "The two tables of `skein sweep` as CSV text: (steps.csv, summary.csv).");
}

}  // namespace skein::python
