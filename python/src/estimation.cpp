// Estimators of the closed loop (estimation/estimator.h, ekf.h, smoother.h, ml.h), the snapshot localizer
// (estimation/localizer.h) and estimation over measurement logs (io/measurement_log.h,
// sim/replay.h). A Python subclass of skein.Estimator is a C++ Estimator (PyEstimator below).
#include <cmath>
#include <pybind11/stl/filesystem.h>

#include <filesystem>
#include <memory>
#include <string>

#include "bindings.h"
#include "skein/estimation/ekf.h"
#include "skein/estimation/smoother.h"
#include "skein/estimation/estimator.h"
#include "skein/estimation/localizer.h"
#include "skein/estimation/ml.h"
#include "skein/io/measurement_log.h"
#include "skein/io/readings.h"
#include "skein/sim/replay.h"
#include "skein/sim/simulator.h"

namespace skein::python {

Epoch epoch_of(const EstimatorInput& in) {
  Epoch e;
  e.z = in.z;
  e.known = in.known;
  e.baseline_m = in.known.cols() > 1 ? in.known(0, 1) : 0.0;
  e.frame = in.frame;
  if (in.commands) e.commands = *in.commands;
  if (in.user_motion) e.user_motion = *in.user_motion;
  return e;
}

namespace {

/// The trampoline of skein.Estimator: each call takes the GIL (the closed loop and simulate()'s
/// worker threads call it without) and forwards to the Python method. estimate() receives an
/// Epoch (a copy of the EstimatorInput) and returns the D × (N+1) estimate, or the pair
/// (estimate, unobservable).
class PyEstimator : public Estimator {
 public:
  void reset(const Points& initial) override {
    PYBIND11_OVERRIDE_PURE(void, Estimator, reset, initial);
  }

  Points estimate(const EstimatorInput& in, EstimateInfo* info) override {
    py::gil_scoped_acquire gil;
    const py::function f = py::get_override(static_cast<const Estimator*>(this), "estimate");
    if (!f) throw py::type_error("skein.Estimator subclass does not define estimate()");
    const py::object r = f(epoch_of(in));
    py::object value = r;
    bool unobservable = false;
    if (py::isinstance<py::tuple>(r)) {
      const auto t = r.cast<py::tuple>();
      if (t.size() != 2) throw py::value_error("Estimator.estimate: an array or (array, unobservable) expected");
      value = t[0];
      unobservable = t[1].cast<bool>();
    }
    Points p = value.cast<Points>();
    if (p.rows() != in.known.rows() || !p.allFinite())
      throw py::value_error("Estimator.estimate: a finite D × (N+1) array expected (D = " +
                            std::to_string(in.known.rows()) + "), got " + std::to_string(p.rows()) + " × " +
                            std::to_string(p.cols()));
    if (info) info->unobservable = unobservable;
    return p;
  }

  Eigen::MatrixXd node_covariance(int n) const override {
    py::gil_scoped_acquire gil;
    const py::function f = py::get_override(static_cast<const Estimator*>(this), "node_covariance");
    if (!f) return {};
    const py::object r = f(n);
    return r.is_none() ? Eigen::MatrixXd() : r.cast<Eigen::MatrixXd>();
  }
};

/// An Estimator the closed loop owns that forwards to one owned by Python (a C++ estimator
/// bound to Python or a Python subclass), keeping the Python object alive.
class BorrowedEstimator final : public Estimator {
 public:
  explicit BorrowedEstimator(py::object owner) : owner_(std::move(owner)), target_(owner_.cast<Estimator*>()) {}
  ~BorrowedEstimator() override {
    py::gil_scoped_acquire gil;
    owner_ = py::object();
  }
  BorrowedEstimator(const BorrowedEstimator&) = delete;
  BorrowedEstimator& operator=(const BorrowedEstimator&) = delete;
  void reset(const Points& initial) override { target_->reset(initial); }
  Points estimate(const EstimatorInput& in, EstimateInfo* info) override { return target_->estimate(in, info); }
  Eigen::MatrixXd node_covariance(int n) const override { return target_->node_covariance(n); }

 private:
  py::object owner_;
  Estimator* target_;
};

py::array_t<double> covariances(const std::vector<Eigen::MatrixXd>& c, Eigen::Index d) {
  py::array_t<double> out({static_cast<py::ssize_t>(c.size()), static_cast<py::ssize_t>(d), static_cast<py::ssize_t>(d)});
  auto o = out.mutable_unchecked<3>();
  for (std::size_t n = 0; n < c.size(); ++n)
    for (Eigen::Index r = 0; r < d; ++r)
      for (Eigen::Index k = 0; k < d; ++k)
        o(static_cast<py::ssize_t>(n), r, k) = c[n].size() ? c[n](r, k) : std::numeric_limits<double>::quiet_NaN();
  return out;
}

py::array_t<long> pairs_of(const std::vector<ReceivedLink>& links) {
  py::array_t<long> pairs({static_cast<py::ssize_t>(links.size()), py::ssize_t{2}});
  auto p = pairs.mutable_unchecked<2>();
  for (std::size_t l = 0; l < links.size(); ++l) {
    p(static_cast<py::ssize_t>(l), 0) = links[l].i;
    p(static_cast<py::ssize_t>(l), 1) = links[l].j;
  }
  return pairs;
}

void bind_inputs(py::module_& m) {
  py::class_<Received>(m, "Received",
                       "One step's measurements as an estimator receives them (estimation/estimator.h): node pairs, "
                       "ranges, bearings, and the radio's own LOS verdicts where it gives them.")
      .def(py::init([](const py::object& pairs, const py::object& range, const py::object& bearing,
                       const py::object& reported_los, const py::object& range_sigma) {
             Received z;
             for (const Link& l : links_from_arrays(pairs, py::none()))
               z.links.push_back({l.i, l.j, std::nullopt, std::nullopt});
             if (!reported_los.is_none()) {
               const auto flags = reported_los.cast<std::vector<std::optional<bool>>>();
               if (flags.size() != z.links.size()) throw py::value_error("reported_los: one entry per link expected");
               for (std::size_t l = 0; l < flags.size(); ++l) z.links[l].reported_los = flags[l];
             }
             if (!range_sigma.is_none()) {
               const auto sigmas = range_sigma.cast<std::vector<std::optional<double>>>();
               if (sigmas.size() != z.links.size()) throw py::value_error("range_sigma: one entry per link expected");
               for (std::size_t l = 0; l < sigmas.size(); ++l) {
                 if (sigmas[l] && !(std::isfinite(*sigmas[l]) && *sigmas[l] > 0.0))
                   throw py::value_error("range_sigma: each entry a standard deviation in m > 0, or None");
                 z.links[l].sigma_m = sigmas[l];
               }
             }
             if (!range.is_none()) z.range = range.cast<Eigen::VectorXd>();
             if (!bearing.is_none()) z.bearing = bearing.cast<Eigen::MatrixXd>();
             return z;
           }),
           py::arg("links"), py::arg("range") = py::none(), py::arg("bearing") = py::none(),
           py::arg("reported_los") = py::none(), py::arg("range_sigma") = py::none(),
           "links: (L, 2) node pairs i < j; range: L ranges [m] (ranging); bearing: (D−1) × L angles [rad] "
           "(bearing); reported_los: L entries True/False/None; range_sigma: L per-reading standard deviations "
           "[m] or None (the gaussian law's, overriding the scenario's spread).")
      .def_property_readonly("links", [](const Received& z) { return pairs_of(z.links); }, "(L, 2) node pairs i < j.")
      .def_property_readonly(
          "reported_los",
          [](const Received& z) {
            std::vector<std::optional<bool>> f;
            for (const auto& l : z.links) f.push_back(l.reported_los);
            return f;
          },
          "Per link the radio's LOS verdict, None when it gives none.")
      .def_property_readonly(
          "range_sigma",
          [](const Received& z) {
            std::vector<std::optional<double>> s;
            for (const auto& l : z.links) s.push_back(l.sigma_m);
            return s;
          },
          "Per link the range reading's own σ [m], None when the radio gives none.")
      .def_readonly("range", &Received::range, "Ranges per link [m]; empty without ranging.")
      .def_readonly("bearing", &Received::bearing, "(D−1) × L angles [rad]; empty without bearing.");

  py::class_<Epoch>(m, "Epoch",
                    "The inputs of one estimation step (EstimatorInput, owned: io/readings.h Epoch): the "
                    "measurements, the known nodes, the frame's pose, the commands sent at k − 1 and a walking "
                    "user's own step.")
      .def(py::init([](Received z, const Points& known, RelativeFrame frame, std::optional<Points> commands,
                       std::optional<Vec> user_motion, int k, double t_s) {
             Epoch e;
             e.k = k;
             e.t_s = t_s;
             e.z = std::move(z);
             e.known = known;
             e.baseline_m = known.cols() > 1 ? known(0, 1) : 0.0;
             e.frame = std::move(frame);
             e.commands = std::move(commands);
             e.user_motion = std::move(user_motion);
             return e;
           }),
           py::arg("z"), py::arg("known"), py::arg("frame"), py::arg("commands") = py::none(),
           py::arg("user_motion") = py::none(), py::arg("k") = 0, py::arg("t_s") = 0.0,
           "z: Received; known: D × 2 (the user at the origin, UAV 1 at (d1, 0[, 0])); frame: the frame's pose in "
           "the obstacle map; commands: D × N steps sent at k − 1 (None at k = 0); user_motion: a walking user's "
           "step since k − 1 (None: static).")
      .def_readonly("k", &Epoch::k, "Step (epoch) number.")
      .def_readonly("t_s", &Epoch::t_s, "Time [s].")
      .def_readonly("z", &Epoch::z, "The measurements (Received).")
      .def_readonly("baseline_m", &Epoch::baseline_m, "d1, the user's distance to UAV 1 [m].")
      .def_readonly("known", &Epoch::known, "D × 2 known nodes.")
      .def_readonly("frame", &Epoch::frame, "The frame's pose in the obstacle map (LOS prediction only).")
      .def_readonly("commands", &Epoch::commands, "D × N steps sent at k − 1, or None.")
      .def_readonly("user_motion", &Epoch::user_motion, "A walking user's own step since k − 1, or None.");
}

void bind_estimators(py::module_& m) {
  py::class_<Estimator, PyEstimator>(
      m, "Estimator",
      "A position estimator of the closed loop (estimation/estimator.h); one instance per trial. Subclass it "
      "in Python (call super().__init__()) and define reset(initial), estimate(epoch) returning the D × (N+1) "
      "estimate (or (estimate, unobservable)), and optionally node_covariance(n). The C++ loop calls it with "
      "the GIL taken.")
      .def(py::init<>())
      .def("reset", &Estimator::reset, py::arg("initial"),
           "Starts a trial at the D × (N+1) launch formation θ⁽⁰⁾ (relative frame).")
      .def(
          "estimate",
          [](Estimator& self, const Epoch& epoch, bool return_info) -> py::object {
            EstimateInfo info;
            Points p = self.estimate(estimator_input(epoch), &info);
            if (return_info) return py::make_tuple(std::move(p), info.unobservable);
            return py::cast(std::move(p));
          },
          py::arg("epoch"), py::arg("return_info") = false,
          "θ̂⁽ᵏ⁾, D × (N+1) in the relative frame (columns 0 and 1 the known nodes); with return_info the pair "
          "(estimate, unobservable).")
      .def("node_covariance", &Estimator::node_covariance, py::arg("n"),
           "Node n's D × D covariance at the last estimate (empty if the estimator keeps none).");

  py::class_<EkfEstimator, Estimator>(m, "EkfEstimator",
                                      "`estimator: ekf`, the iterated EKF in information form (estimation/ekf.h).")
      .def(py::init([](const SensorModel& model, const py::object& obstacles, double actuation_noise_m, int iterations,
                       double gate_sigma, const std::string& solver, int launch_epochs) {
             EkfOptions o;
             o.actuation_noise_m = actuation_noise_m;
             o.iterations = iterations;
             o.gate_sigma = gate_sigma;
             o.launch_epochs = launch_epochs;
             o.solver = linear_solver(solver);
             return std::make_unique<EkfEstimator>(model, boxes_from(obstacles), o);
           }),
           py::arg("model"), py::arg("obstacles") = py::none(), py::kw_only(),
           py::arg("actuation_noise_m") = EkfOptions{}.actuation_noise_m, py::arg("iterations") = EkfOptions{}.iterations,
           py::arg("gate_sigma") = EkfOptions{}.gate_sigma, py::arg("solver") = "automatic",
           py::arg("launch_epochs") = EkfOptions{}.launch_epochs,
           "An EKF for a SensorModel and the obstacle boxes (world frame); launch_epochs: the first epochs by the "
           "smoother's window (dense path) or linearized at the launch formation moved by the commands (sparse "
           "path); 0: the filter from the snapshot. Defaults: EkfOptions. Raises ValueError for bad options.")
      .def_property_readonly("covariance", &EkfEstimator::covariance,
                             "Covariance of the current estimate (gauge size²; empty on the sparse path).")
      .def_property_readonly("sparse", &EkfEstimator::sparse, "Runs on the sparse path (decided at its first step).")
      .def_property_readonly("pattern_choices", &EkfEstimator::pattern_choices, "Sparse path: pattern choices so far.");

  py::class_<SmootherEstimator, Estimator>(
      m, "SmootherEstimator", "`estimator: smoother`, the fixed-lag smoother (estimation/smoother.h).")
      .def(py::init([](const SensorModel& model, const py::object& obstacles, int lag, double actuation_noise_m,
                       int iterations, double gate_sigma, const std::string& solver, int sparse_lag, int launch_epochs) {
             SmootherOptions o;
             o.lag = lag;
             o.actuation_noise_m = actuation_noise_m;
             o.iterations = iterations;
             o.gate_sigma = gate_sigma;
             o.solver = linear_solver(solver);
             o.sparse_lag = sparse_lag;
             o.launch_epochs = launch_epochs;
             return std::make_unique<SmootherEstimator>(model, boxes_from(obstacles), o);
           }),
           py::arg("model"), py::arg("obstacles") = py::none(), py::kw_only(), py::arg("lag") = SmootherOptions{}.lag,
           py::arg("actuation_noise_m") = SmootherOptions{}.actuation_noise_m,
           py::arg("iterations") = SmootherOptions{}.iterations, py::arg("gate_sigma") = SmootherOptions{}.gate_sigma,
           py::arg("solver") = "automatic", py::arg("sparse_lag") = SmootherOptions{}.sparse_lag,
           py::arg("launch_epochs") = SmootherOptions{}.launch_epochs,
           "A smoother for a SensorModel and the obstacle boxes (world frame); solver 'sparse' (automatic for large "
           "range-limited swarms) keeps its window of sparse_lag epochs on the chordal pattern and linearizes its "
           "first launch_epochs epochs at the launch formation moved by the commands. Defaults: SmootherOptions. "
           "Raises ValueError for bad options.")
      .def_property_readonly("covariance", &SmootherEstimator::covariance,
                             "The newest epoch's marginal covariance (gauge size²; empty on the sparse path).")
      .def_property_readonly("sparse", &SmootherEstimator::sparse, "Runs on the sparse path (decided at its first step).")
      .def_property_readonly("window", &SmootherEstimator::window, "Epochs in the window.");

  py::class_<MlEstimator, Estimator>(m, "MlEstimator",
                                     "`estimator: ml`, the snapshot ML localizer on each step, warm-started (estimation/ml.h).")
      .def(py::init([](const SensorModel& model, const py::object& obstacles, bool covariance) {
             return std::make_unique<MlEstimator>(model, boxes_from(obstacles), MlOptions{covariance});
           }),
           py::arg("model"), py::arg("obstacles") = py::none(), py::kw_only(), py::arg("covariance") = false,
           "An ML estimator; covariance: compute κ at each estimate (node_covariance).");

  m.def(
      "make_estimator",
      [](const Scenario& s) -> py::object {
        std::unique_ptr<Estimator> e = make_estimator(s);
        if (!e) return py::none();
        if (auto* ekf = dynamic_cast<EkfEstimator*>(e.get())) {
          e.release();
          return py::cast(std::unique_ptr<EkfEstimator>(ekf));
        }
        if (auto* smoother = dynamic_cast<SmootherEstimator*>(e.get())) {
          e.release();
          return py::cast(std::unique_ptr<SmootherEstimator>(smoother));
        }
        if (auto* ml = dynamic_cast<MlEstimator*>(e.get())) {
          e.release();
          return py::cast(std::unique_ptr<MlEstimator>(ml));
        }
        throw std::logic_error("make_estimator: an estimator of an unknown type");
      },
      py::arg("scenario"),
      "The estimator the scenario asks for (simulation.estimator: EkfEstimator or MlEstimator); None for 'paper'.");
}

void bind_localizer(py::module_& m) {
  py::class_<LocalizerResult>(m, "LocalizerResult", "The snapshot ML localizer's result (estimation/localizer.h).")
      .def_readonly("positions", &LocalizerResult::positions, "D × (N+1) in the relative frame; columns 0, 1 known.")
      .def_readonly("covariance", &LocalizerResult::covariance, "κ at θ̂, gauge size² (empty unless computed).")
      .def_readonly("unobservable", &LocalizerResult::unobservable, "Ids of the UAVs the links cannot fix.")
      .def_readonly("converged", &LocalizerResult::converged, "Levenberg–Marquardt converged.")
      .def_readonly("iterations", &LocalizerResult::iterations, "Levenberg–Marquardt iterations.")
      .def_readonly("cost", &LocalizerResult::cost, "Final −Λ up to a constant.")
      .def_readonly("mirrored", &LocalizerResult::mirrored, "Range-only: the initialization's mirror image was kept.")
      .def_readonly("skipped_measurements", &LocalizerResult::skipped_measurements, "Invalid values skipped.");
  m.def(
      "localize_ml",
      [](const py::object& links, const SensorModel& model, int dimension, int node_count, const Vec& uav1,
         std::optional<Eigen::VectorXd> range, std::optional<Eigen::MatrixXd> bearing, const py::object& los,
         std::optional<Points> prior, std::optional<Points> initial, bool robust, int max_iterations,
         bool compute_covariance) {
        Measurements z;
        z.links = links_from_arrays(links, los);
        if (range) z.range = std::move(*range);
        if (bearing) z.bearing = std::move(*bearing);
        LocalizerOptions o;
        o.dimension = dimension;
        o.node_count = node_count;
        o.uav1 = uav1;
        o.prior = std::move(prior);
        o.initial = std::move(initial);
        o.robust = robust;
        o.max_iterations = max_iterations;
        o.compute_covariance = compute_covariance;
        return localize_ml(z, model, o);
      },
      py::arg("links"), py::arg("model"), py::arg("dimension"), py::arg("node_count"), py::arg("uav1"),
      py::kw_only(), py::arg("range") = py::none(), py::arg("bearing") = py::none(), py::arg("los") = py::none(),
      py::arg("prior") = py::none(), py::arg("initial") = py::none(), py::arg("robust") = LocalizerOptions{}.robust,
      py::arg("max_iterations") = LocalizerOptions{}.max_iterations,
      py::arg("compute_covariance") = LocalizerOptions{}.compute_covariance,
      "Maximum-likelihood positions from one measurement vector (localize_ml): (L, 2) node pairs i < j over "
      "nodes 0..node_count−1, ranges (L) and/or bearings ((D−1) × L) as the model measures, LOS flags choosing "
      "σ0 (all LOS when None), UAV 1's known position (d1, 0[, 0]), an optional prior (reflection) and "
      "initial point. Raises MeasurementError on structurally invalid measurements.");
}

void bind_logs(py::module_& m) {
  py::class_<EpochEstimate>(m, "EpochEstimate", "One epoch's estimate over a log (sim/replay.h).")
      .def_readonly("k", &EpochEstimate::k, "Epoch number.")
      .def_readonly("t_s", &EpochEstimate::t_s, "Time [s].")
      .def_readonly("estimate", &EpochEstimate::estimate, "D × (N+1), relative frame (columns 0, 1 known).")
      .def_property_readonly(
          "covariance",
          [](const EpochEstimate& e) { return covariances(e.covariance, e.estimate.rows()); },
          "Per UAV 1..N the D × D covariance, shape (N, D, D) (zero for known coordinates).")
      .def_readonly("unobservable", &EpochEstimate::unobservable, "Some UAV was not fixed by this epoch's links.")
      .def_readonly("crlb_rmse_m", &EpochEstimate::crlb_rmse_m, "localize: the CRLB's RMSE at the estimate [m]; −1 for track.")
      .def_readonly("heading_bound_rad", &EpochEstimate::heading_bound_rad,
                    "localize: the bound on the frame's heading at the estimate [rad] (inf: unbounded); −1 for track.")
      .def_readonly("mirror_margin", &EpochEstimate::mirror_margin,
                    "2-D: the mirror image's distance in the estimate's own covariance [σ]; NaN in 3-D.")
      .def_readonly("ambiguous", &EpochEstimate::ambiguous, "The mirror image lies within 3σ (mirror_margin < 3).");
  m.def(
      "read_log",
      [](const Scenario& s, const std::filesystem::path& path, bool skip_bad) {
        LogReaderOptions o;
        o.skip_bad = skip_bad;
        MeasurementLogReader log(path, ReadingsModel::from(s), o);
        std::vector<Epoch> epochs;
        for (Epoch e; log.next(e);) epochs.push_back(e);
        return epochs;
      },
      py::arg("scenario"), py::arg("path"), py::arg("skip_bad") = false,
      "The epochs of a measurement log (docs/logs.md) for the scenario, as Epoch inputs of an estimator "
      "(commands empty). Raises InputError naming the file and line on a bad line (unless skip_bad).");
  /// The estimates of `run` over a log read with `options` (and its optional command log).
  const auto replay = [](const Scenario& s, const std::filesystem::path& measurements,
                         const std::optional<std::filesystem::path>& commands, const LogReaderOptions& options,
                         const auto& run) {
    MeasurementLogReader log(measurements, ReadingsModel::from(s), options);
    std::unique_ptr<CommandLogReader> cmd;
    if (commands) cmd = std::make_unique<CommandLogReader>(*commands, s.dimension, s.uav_count());
    std::vector<EpochEstimate> out;
    run(log, cmd.get(), [&](const EpochEstimate& e) { out.push_back(e); });
    return out;
  };
  m.def(
      "track_log",
      [replay](const Scenario& s, const std::filesystem::path& measurements,
               const std::optional<std::filesystem::path>& commands, double window_s, double rate_hz,
               double process_noise, double start_window_s) {
        LogReaderOptions o;
        o.window_s = window_s;
        if (!s.launch_known) o.first_window_s = start_window_s;
        ReplayOptions r;
        r.rate_hz = rate_hz;
        r.process_noise_m_per_sqrt_s = process_noise;
        return replay(s, measurements, commands, o, [&](auto& log, auto* cmd, const auto& f) { track(s, log, cmd, f, r); });
      },
      py::arg("scenario"), py::arg("measurements"), py::arg("commands") = py::none(), py::kw_only(),
      py::arg("window_s") = 0.0, py::arg("rate_hz") = 0.0,
      py::arg("process_noise") = ReplayOptions{}.process_noise_m_per_sqrt_s, py::arg("start_window_s") = 0.5,
      "The EKF over a measurement log and its optional command log (sim/replay.h track, `skein track`): one "
      "EpochEstimate per epoch; an asynchronous log (version 3) per time stamp or in windows of window_s, with the "
      "random walk of process_noise [m/√s] and, with rate_hz, one per tick.");
  m.def(
      "localize_log",
      [replay](const Scenario& s, const std::filesystem::path& measurements,
               const std::optional<std::filesystem::path>& commands, double window_s) {
        LogReaderOptions o;
        o.window_s = window_s;
        return replay(s, measurements, commands, o, [&](auto& log, auto* cmd, const auto& f) { localize(s, log, cmd, f); });
      },
      py::arg("scenario"), py::arg("measurements"), py::arg("commands") = py::none(), py::kw_only(),
      py::arg("window_s") = 0.0,
      "The snapshot ML localizer on each epoch of a measurement log (sim/replay.h localize, `skein localize`), "
      "with the CRLB at each estimate: one EpochEstimate per epoch; an asynchronous log in windows of window_s.");
}

}  // namespace

std::unique_ptr<Estimator> borrow_estimator(py::object estimator) {
  if (estimator.is_none()) return nullptr;
  if (!py::isinstance<Estimator>(estimator)) throw py::type_error("a skein.Estimator expected");
  return std::make_unique<BorrowedEstimator>(std::move(estimator));
}

void bind_estimation(py::module_& m) {
  bind_inputs(m);
  bind_estimators(m);
  bind_localizer(m);
  bind_logs(m);
}

}  // namespace skein::python
