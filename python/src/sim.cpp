// The controller, the closed loop step by step and the Monte Carlo simulation
// (control/controller.h, sim/simulator.h). A Python subclass of skein.Controller overrides the
// control law (PyController below).
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "bindings.h"
#include "skein/control/controller.h"
#include "skein/sim/central_unit.h"
#include "skein/sim/simulator.h"

namespace skein::python {

namespace {

/// The trampoline of skein.Controller: a Python `steps(nominal, positions, obstacles)` returning
/// the D × N steps replaces the law (called with the GIL taken); without one, the C++ law.
class PyController : public Controller {
 public:
  using Controller::Controller;
  using Controller::steps;
  void steps(const Points& nominal, const Points& positions, const std::vector<Box>& obstacles, Points& out,
             ControlStats* stats) override {
    {
      py::gil_scoped_acquire gil;
      const py::function f = py::get_override(static_cast<const Controller*>(this), "steps");
      if (f) {
        out = f(nominal, positions, boxes_to_list(obstacles)).cast<Points>();
        if (out.rows() != nominal.rows() || out.cols() != nominal.cols() || !out.allFinite())
          throw py::value_error("Controller.steps: a finite " + std::to_string(nominal.rows()) + " × " +
                                std::to_string(nominal.cols()) + " array expected, got " + std::to_string(out.rows()) +
                                " × " + std::to_string(out.cols()));
        return;
      }
    }
    Controller::steps(nominal, positions, obstacles, out, stats);
  }
};

/// A Controller the closed loop owns that forwards to one owned by Python, keeping it alive.
class BorrowedController final : public Controller {
 public:
  BorrowedController(py::object owner, int uav_count)
      : Controller(owner.cast<Controller&>().options(), uav_count), owner_(std::move(owner)),
        target_(owner_.cast<Controller*>()) {}
  ~BorrowedController() override {
    py::gil_scoped_acquire gil;
    owner_ = py::object();
  }
  BorrowedController(const BorrowedController&) = delete;
  BorrowedController& operator=(const BorrowedController&) = delete;
  using Controller::steps;
  void steps(const Points& nominal, const Points& positions, const std::vector<Box>& obstacles, Points& out,
             ControlStats* stats) override {
    target_->steps(nominal, positions, obstacles, out, stats);
  }

 private:
  py::object owner_;
  Controller* target_;
};

py::dict stats_dict(const ControlStats& s) {
  py::dict d;
  d["activated"] = s.activated;
  d["projected"] = s.projected;
  d["slides"] = s.slides;
  d["stopped"] = s.stopped;
  return d;
}

void bind_controller(py::module_& m) {
  py::class_<ControllerOptions>(m, "ControllerOptions", "The projected-gradient law's options (control/controller.h).")
      .def(py::init<>())
      .def_static("from_scenario", &controller_options, py::arg("scenario"),
                  "The options of a scenario's controller (its control block; a walking user widens d_S).")
      .def_readwrite("step_m", &ControllerOptions::step_m, "γ = v Δt [m].")
      .def_readwrite("safety_distance_m", &ControllerOptions::safety_distance_m, "d_S [m].")
      .def_readwrite("obstacle_distance_m", &ControllerOptions::obstacle_distance_m, "d_O [m].")
      .def_property(
          "policy", [](const ControllerOptions& o) { return std::string(to_string(o.policy)); },
          [](ControllerOptions& o, const std::string& p) { o.policy = parse_control_policy(p, "<python>", "policy"); },
          "'paper' or 'guarded'.")
      .def_readwrite("tolerance", &ControllerOptions::tolerance, "Numerical slack of the feasibility tests [m].")
      .def_readwrite("noise_margin_m", &ControllerOptions::noise_margin_m, "guarded: margin against actuation error [m].")
      .def_readwrite("user_step_m", &ControllerOptions::user_step_m, "A walking user's step per control step [m].");

  py::class_<Controller, PyController>(
      m, "Controller",
      "The formation controller (control/controller.h), one per trial. Subclass it in Python (call "
      "super().__init__(options, uav_count)) and define steps(nominal, positions, obstacles) returning the D × N "
      "steps: it replaces the law in a ClosedLoop; super().steps(...) is the C++ law.")
      .def(py::init<const ControllerOptions&, int>(), py::arg("options"), py::arg("uav_count"))
      .def(
          "steps",
          [](Controller& self, const Points& nominal, const Points& positions, const py::object& obstacles) {
            Points out;
            self.Controller::steps(nominal, positions, boxes_from(obstacles), out);
            return out;
          },
          py::arg("nominal"), py::arg("positions"), py::arg("obstacles") = py::none(),
          "The C++ law's safe steps: `nominal` D × N nominal steps, `positions` D × (N+1) true positions (column "
          "0 the user), `obstacles` (min, max) boxes, all in the world frame. Returns D × N.")
      .def_property_readonly("options", &Controller::options, "The controller's options.");
  m.def("nominal_step", py::overload_cast<const VecRef&, const VecRef&, double>(&nominal_step), py::arg("estimate"),
        py::arg("target"), py::arg("step_m"),
        "s = −min(γ, ‖e‖) e/‖e‖ with e = estimate − target (eq. (19)–(20)); zero when e = 0.");
}

void bind_closed_loop(py::module_& m) {
  py::class_<ClosedLoop>(
      m, "ClosedLoop",
      "One trial of the closed loop step by step (sim/simulator.h): constructed at step 0 (frame, truth, "
      "estimate observed), step() controls from the estimate, moves and observes the next step. Array "
      "properties are copies.")
      .def(py::init([](Scenario scenario, int trial, py::object estimator, py::object controller) {
             const int n = scenario.uav_count();
             std::unique_ptr<Controller> c;
             if (!controller.is_none()) {
               if (!py::isinstance<Controller>(controller)) throw py::type_error("controller: a skein.Controller expected");
               c = std::make_unique<BorrowedController>(std::move(controller), n);
             }
             return std::make_unique<ClosedLoop>(std::move(scenario), trial, borrow_estimator(std::move(estimator)),
                                                 std::move(c));
           }),
           py::arg("scenario"), py::arg("trial") = 0, py::arg("estimator") = py::none(),
           py::arg("controller") = py::none(),
           "Trial `trial` of the scenario (its own random stream), with the caller's Estimator and Controller "
           "when given (Python subclasses welcome), otherwise the scenario's.")
      .def("step", &ClosedLoop::step, "Control from the current estimate, world update, then frame and estimate of k + 1.")
      .def_property_readonly("done", &ClosedLoop::done, "k has reached simulation.steps.")
      .def_property_readonly("k", &ClosedLoop::k, "The current step.")
      .def_property_readonly("world", &ClosedLoop::world, py::return_value_policy::copy, "D × (N+1) true positions in the world (column 0 the user).")
      .def_property_readonly("frame", &ClosedLoop::frame, py::return_value_policy::copy, "This step's relative frame.")
      .def_property_readonly("truth", &ClosedLoop::truth, py::return_value_policy::copy, "D × (N+1) true positions in the relative frame.")
      .def_property_readonly("estimate", &ClosedLoop::estimate, py::return_value_policy::copy, "D × (N+1) estimate in the relative frame.")
      .def_property_readonly("received", &ClosedLoop::received, py::return_value_policy::copy, "What the estimator received (empty under the paper's model).")
      .def_property_readonly("known", &ClosedLoop::known, py::return_value_policy::copy, "D × 2 known nodes of this step.")
      .def_property_readonly(
          "commands", [](const ClosedLoop& l) -> std::optional<Points> { return l.commands() ? std::optional<Points>(*l.commands()) : std::nullopt; },
          "D × N steps sent at k − 1 (relative frame of k − 1); None at k = 0.")
      .def_property_readonly(
          "user_motion", [](const ClosedLoop& l) -> std::optional<Vec> { return l.user_motion() ? std::optional<Vec>(*l.user_motion()) : std::nullopt; },
          "A walking user's own step since k − 1; None at k = 0 or for a static user.")
      .def_property_readonly(
          "epoch",
          [](const ClosedLoop& l) {
            return epoch_of(EstimatorInput{l.received(), l.known(), l.frame(), l.commands(), l.user_motion()});
          },
          "This step's estimator input as an Epoch.")
      .def_property_readonly("unobservable", &ClosedLoop::unobservable, "Some UAV was not fixed by this step's links.")
      .def_property_readonly("bound_trace", &ClosedLoop::bound_trace, "tr J_k⁻¹ of the posterior CRLB, −1 if it does not run.")
      .def_property_readonly("control_stats", [](const ClosedLoop& l) { return stats_dict(l.control_stats()); },
                             "The controller's counters so far (dict).")
      .def_property_readonly("scenario", &ClosedLoop::scenario, "The loop's scenario.")
      .def(
          "node_covariance",
          [](const ClosedLoop& l, int n) {
            const Estimator* e = l.central_unit().estimator();
            return e ? e->node_covariance(n) : Eigen::MatrixXd();
          },
          py::arg("n"), "The estimator's D × D covariance of node n (empty without one or when it keeps none).")
      .def(
          "metrics",
          [](const ClosedLoop& l) {
            Eigen::VectorXd err2(l.scenario().uav_count());
            const StepMetrics s = step_metrics(l, err2.data());
            py::dict d;
            d["estimation_error2"] = s.estimation_error2;
            d["min_separation_m"] = s.min_separation_m;
            d["min_clearance_m"] = s.min_clearance_m;
            d["target_error2"] = err2;
            return d;
          },
          "This step's metrics of simulate(): estimation_error2, min_separation_m, min_clearance_m (inf without "
          "obstacles) and target_error2 per UAV (N,).");
}

/// A read-only numpy view of a vector of the result (kept alive by the view).
py::array_t<double> view(const std::vector<double>& v, const py::object& owner) {
  py::array_t<double> a(static_cast<py::ssize_t>(v.size()), v.data(), owner);
  a.attr("flags").attr("writeable") = false;
  return a;
}

py::array_t<double> trajectory(const std::vector<Points>& t) {
  const py::ssize_t d = t.empty() ? 0 : t.front().rows(), n = t.empty() ? 0 : t.front().cols();
  py::array_t<double> out({static_cast<py::ssize_t>(t.size()), d, n});
  auto o = out.mutable_unchecked<3>();
  for (std::size_t k = 0; k < t.size(); ++k)
    for (py::ssize_t r = 0; r < d; ++r)
      for (py::ssize_t c = 0; c < n; ++c) o(static_cast<py::ssize_t>(k), r, c) = t[k](r, c);
  return out;
}

void bind_simulation(py::module_& m) {
  py::class_<Simulation>(m, "SimulationResult",
                         "The Monte Carlo result of simulate() (sim/simulator.h). Curves are read-only views.")
      .def_readonly("summary", &Simulation::summary, "summary.json of `skein simulate` as a dict (same keys and values).")
      .def_property_readonly("rmse_m", [](py::object self) { return view(self.cast<Simulation&>().result.rmse_m, self); },
                             "RMSE⁽ᵏ⁾ of the formation, k = 0..K [m] (eq. (22)).")
      .def_property_readonly(
          "estimation_rmse_m", [](py::object self) { return view(self.cast<Simulation&>().result.estimation_rmse_m, self); },
          "Estimation error per step [m] (what the CRLB's RMSE bounds).")
      .def_property_readonly(
          "estimation_rmse_se_m", [](py::object self) { return view(self.cast<Simulation&>().result.estimation_rmse_se_m, self); },
          "Monte Carlo standard error of estimation_rmse_m [m].")
      .def_property_readonly(
          "bound_rmse_m", [](py::object self) { return view(self.cast<Simulation&>().result.bound_rmse_m, self); },
          "The posterior CRLB per step [m]; empty unless it ran (ekf with simulation.bound).")
      .def_property_readonly(
          "nees", [](py::object self) { return view(self.cast<Simulation&>().result.nees, self); },
          "The NEES per coordinate of UAVs 2…N per step (1: the claimed covariance is the error's); empty when "
          "the estimator gives no covariance.")
      .def_property_readonly(
          "nees_dof", [](py::object self) { return view(self.cast<Simulation&>().result.nees_dof, self); },
          "Per step the coordinates the NEES sums over (the χ²'s degrees of freedom).")
      .def_property_readonly("final_rmse_m", [](const Simulation& s) { return s.result.final_rmse_m; }, "RMSE⁽ᴷ⁾ [m].")
      .def_property_readonly("min_separation_m", [](const Simulation& s) { return s.result.min_separation_m; },
                             "Smallest UAV separation over all trials and steps [m].")
      .def_property_readonly("separation_violations", [](const Simulation& s) { return s.result.separation_violations; },
                             "Steps (summed over trials) with some d_ij < d_S.")
      .def_property_readonly("min_clearance_m", [](const Simulation& s) { return s.result.min_clearance_m; },
                             "Smallest obstacle clearance [m] (inf without obstacles).")
      .def_property_readonly("clearance_violations", [](const Simulation& s) { return s.result.clearance_violations; },
                             "Steps with some clearance < d_O.")
      .def_property_readonly("unobservable_steps", [](const Simulation& s) { return s.result.unobservable_steps; },
                             "Steps whose Fisher information was floored.")
      .def_property_readonly("trials", [](const Simulation& s) { return s.result.trials; }, "Trials run.")
      .def_property_readonly("steps", [](const Simulation& s) { return s.result.steps; }, "Steps per trial K.")
      .def_property_readonly("not_converged_trials", [](const Simulation& s) { return s.result.not_converged_trials; },
                             "Trials with some UAV ending beyond the convergence distance.")
      .def_property_readonly("not_converged_uavs", [](const Simulation& s) { return s.result.not_converged_uavs; },
                             "Per UAV (index i−1): trials in which it did not converge.")
      .def_property_readonly("control", [](const Simulation& s) { return stats_dict(s.result.control); },
                             "The controller's counters summed over trials (dict).")
      .def_property_readonly("seconds", [](const Simulation& s) { return s.result.seconds; }, "Wall time [s].")
      .def_property_readonly("threads", [](const Simulation& s) { return s.result.threads; }, "Threads used.")
      .def_property_readonly("trajectory_truth", [](const Simulation& s) { return trajectory(s.result.trajectory.truth); },
                             "Trial 0's true positions in the world, shape (K+1, D, N) (empty unless recorded).")
      .def_property_readonly(
          "trajectory_estimate", [](const Simulation& s) { return trajectory(s.result.trajectory.estimate); },
          "Trial 0's estimates in the world, shape (K+1, D, N) (empty unless recorded).")
      .def_property_readonly("targets_world", [](const Simulation& s) { return s.result.targets_world; },
                             "D × N targets mapped to the world with the start frame.");

  m.def(
      "simulate",
      [](Scenario s, std::optional<int> trials, int threads, std::optional<int> steps, std::optional<std::uint64_t> seed,
         const py::object& estimator, bool record_trajectory, const py::object& progress) {
        if (trials) s.simulation.trials = *trials;
        if (steps) s.simulation.steps = *steps;
        if (seed) s.simulation.seed = *seed;
        if (s.simulation.trials < 1 || s.simulation.steps < 1) throw py::value_error("trials and steps must be ≥ 1");
        SimulationOptions o;
        o.threads = threads;
        o.record_trajectory = record_trajectory;
        // The callables are shared by the worker threads: copies of the shared_ptr touch no
        // Python reference count, and the last one drops the object with the GIL taken.
        const auto hold = [](const py::object& f) {
          return std::shared_ptr<py::object>(new py::object(f), [](py::object* p) {
            py::gil_scoped_acquire gil;
            delete p;
          });
        };
        if (!estimator.is_none()) {
          if (!PyCallable_Check(estimator.ptr())) throw py::type_error("estimator: a callable scenario -> Estimator expected");
          o.estimator = [f = hold(estimator)](const Scenario& sc) {
            py::gil_scoped_acquire gil;
            return borrow_estimator((*f)(py::cast(sc, py::return_value_policy::copy)));
          };
        }
        if (!progress.is_none())
          o.progress = [f = hold(progress)](int done, int total) {
            py::gil_scoped_acquire gil;
            (*f)(done, total);
          };
        SimulationResult result;
        {
          py::gil_scoped_release release;
          result = simulate(s, o);
        }
        return make_simulation(s, std::move(result));
      },
      py::arg("scenario"), py::arg("trials") = py::none(), py::arg("threads") = 0, py::kw_only(),
      py::arg("steps") = py::none(), py::arg("seed") = py::none(), py::arg("estimator") = py::none(),
      py::arg("record_trajectory") = true, py::arg("progress") = py::none(),
      "Runs the closed-loop Monte Carlo (`skein simulate`): simulation.trials trials (or `trials`) of "
      "simulation.steps steps (or `steps`) on `threads` threads (0: all cores), bit-identical whatever the "
      "thread count. `estimator`: a callable scenario -> Estimator called once per trial (from worker threads, "
      "with the GIL), replacing the scenario's; `progress(done, total)` after each trial. The GIL is released "
      "while C++ runs.");
}

}  // namespace

Simulation make_simulation(const Scenario& scenario, SimulationResult result) {
  Simulation out;
  out.summary = py::module_::import("json").attr("loads")(simulation_summary_json(scenario, result));
  out.result = std::move(result);
  return out;
}

void bind_sim(py::module_& m) {
  bind_controller(m);
  bind_closed_loop(m);
  bind_simulation(m);
}

}  // namespace skein::python
