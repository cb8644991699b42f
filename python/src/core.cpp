// Errors, geometry, the relative frame and scenarios (core/, io/scenario.h).
#include <pybind11/stl/filesystem.h>

#include <cmath>
#include <filesystem>
#include <string>

#include "bindings.h"
#include "skein/core/error.h"
#include "skein/core/frame.h"
#include "skein/io/scenario.h"
#include "skein/sim/reference.h"

namespace skein::python {

std::vector<Link> links_from_arrays(const py::object& pairs, const py::object& los) {
  // numpy's own conversion (no copy for a C-ordered int64 array), read in place.
  const auto ij = py::array_t<long, py::array::c_style | py::array::forcecast>::ensure(pairs);
  if (!ij) throw py::value_error("links: an (L, 2) integer array of node pairs expected");
  if (!(ij.ndim() == 2 && ij.shape(1) == 2) && ij.size() > 0)
    throw py::value_error("links: an (L, 2) array of node pairs expected, got shape " +
                          py::repr(py::getattr(ij, "shape")).cast<std::string>());
  const std::size_t count = ij.size() > 0 ? static_cast<std::size_t>(ij.shape(0)) : 0;
  std::vector<Link> links(count);
  const long* p = ij.data();
  for (std::size_t l = 0; l < count; ++l) links[l] = {static_cast<int>(p[2 * l]), static_cast<int>(p[2 * l + 1]), true};
  if (!los.is_none()) {
    const auto flags = py::array_t<bool, py::array::c_style | py::array::forcecast>::ensure(los);
    if (!flags || flags.ndim() != 1 || static_cast<std::size_t>(flags.size()) != count)
      throw py::value_error("los: one flag per link expected (" + std::to_string(count) + ")");
    const bool* f = flags.data();
    for (std::size_t l = 0; l < count; ++l) links[l].los = f[l];
  }
  return links;
}

std::vector<Box> boxes_from(const py::object& obstacles) {
  std::vector<Box> boxes;
  if (obstacles.is_none()) return boxes;
  for (const py::handle b : obstacles) {
    const auto pair = py::cast<py::sequence>(b);
    if (pair.size() != 2) throw py::value_error("obstacles: (min, max) pairs of D-vectors expected");
    boxes.push_back({py::cast<Vec>(pair[0]), py::cast<Vec>(pair[1])});
  }
  return boxes;
}

py::list boxes_to_list(const std::vector<Box>& boxes) {
  py::list out;
  for (const Box& b : boxes) out.append(py::make_tuple(b.min, b.max));
  return out;
}

namespace {

/// Raises skein.InputError (a ValueError) with the C++ exception's message and its parts as
/// the attributes `file`, `key` and `message`.
void bind_errors(py::module_& m) {
  static py::exception<InputError> input_error(m, "InputError", PyExc_ValueError);
  input_error.doc() =
      "Bad user input (a scenario, a log, an argument): str() reads '<source>: <key>: <message>', the text the "
      "CLI prints after 'skein: error: '. Attributes: file, key, message.";
  static py::exception<MeasurementError> measurement_error(m, "MeasurementError", PyExc_ValueError);
  measurement_error.doc() =
      "Measurements structurally invalid for the call (a link naming a node that does not exist, sizes that do "
      "not match the links).";
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InputError& e) {
      py::object err = py::reinterpret_borrow<py::object>(input_error.ptr())(e.what());
      err.attr("file") = e.file();
      err.attr("key") = e.key();
      err.attr("message") = e.message();
      PyErr_SetObject(input_error.ptr(), err.ptr());
    } catch (const MeasurementError& e) {
      PyErr_SetString(measurement_error.ptr(), e.what());
    }
  });
}

py::dict sensing_dict(const Sensing& s) {
  py::dict d;
  d["model"] = to_string(s.model);
  py::dict r;
  r["law"] = to_string(s.ranging.law);
  r["noise"] = to_string(s.ranging.noise);
  if (s.ranging.noise == RangingNoise::student_t) r["dof"] = s.ranging.dof;
  if (s.ranging.noise == RangingNoise::excess) {
    r["excess_probability"] = s.ranging.excess_probability;
    r["excess_mean_m"] = s.ranging.excess_mean_m;
  }
  if (s.ranging.law == RangingLaw::rss) {
    r["sigma_sh_db"] = s.ranging.sigma_sh_db;
    r["path_loss_exponent"] = s.ranging.path_loss_exponent;
    r["nlos_bias_db"] = s.ranging.nlos_bias_db;
    r["reference_power_dbm"] = s.ranging.reference_power_dbm ? py::cast(*s.ranging.reference_power_dbm) : py::none();
  } else {
    r["sigma_m"] = s.ranging.sigma_m;
    r["sigma_per_m"] = s.ranging.sigma_per_m;
    r["nlos_sigma_m"] = s.ranging.nlos_sigma_m.value_or(s.ranging.sigma_m);
  }
  d["ranging"] = r;
  py::dict b;
  b["sigma_deg"] = s.bearing.sigma_deg;
  d["bearing"] = b;
  d["xi"] = s.xi;
  d["max_range_m"] = std::isfinite(s.max_range_m) ? py::cast(s.max_range_m) : py::none();
  return d;
}

py::dict control_dict(const ControlParams& c) {
  py::dict d;
  d["speed"] = c.speed;
  d["dt"] = c.dt;
  d["safety_distance"] = c.safety_distance;
  d["obstacle_distance"] = c.obstacle_distance;
  d["policy"] = to_string(c.policy);
  d["actuation_noise_m"] = c.actuation_noise_m;
  return d;
}

py::dict simulation_dict(const SimulationParams& s) {
  py::dict d;
  d["steps"] = s.steps;
  d["trials"] = s.trials;
  d["seed"] = s.seed;
  d["estimator"] = to_string(s.estimator);
  d["bound"] = s.bound;
  d["launch_epochs"] = s.launch_epochs;
  return d;
}

void bind_frame(py::module_& m) {
  py::class_<RelativeFrame>(m, "RelativeFrame",
                            "A rigid frame p_rel = rotation · (p_world − origin) (core/frame.h): origin the user, "
                            "+x toward UAV 1.")
      .def(py::init([](const Vec& origin, const Eigen::MatrixXd& rotation) { return RelativeFrame{origin, rotation}; }),
           py::arg("origin"), py::arg("rotation"), "A frame from its origin (D) and its D × D rotation.")
      .def_readonly("origin", &RelativeFrame::origin, "The origin in the world, a D-vector [m].")
      .def_readonly("rotation", &RelativeFrame::rotation, "D × D rotation, rows the frame's axes in the world.")
      .def("to_relative", py::overload_cast<const Points&>(&RelativeFrame::to_relative, py::const_), py::arg("world"),
           "D × M world positions into the frame.")
      .def("to_world", py::overload_cast<const Points&>(&RelativeFrame::to_world, py::const_), py::arg("relative"),
           "D × M positions of the frame into the world.")
      .def("__repr__", [](const RelativeFrame& f) {
        return "RelativeFrame(origin=" + py::repr(py::cast(f.origin)).cast<std::string>() + ")";
      });
  m.def(
      "relative_frame",
      [](const Points& nodes, double tolerance_m) -> py::object {
        auto f = relative_frame(nodes, tolerance_m);
        return f ? py::cast(*f) : py::none();
      },
      py::arg("nodes"), py::arg("tolerance_m") = 1e-9,
      "The anchor-free frame of D × M nodes (column 0 the user, 1 UAV 1, 2 UAV 2); None when undefined (UAV 1 "
      "on the user, or in 3-D UAV 2 on the user–UAV 1 line).");
}

void bind_sensor_model(py::module_& m) {
  py::class_<SensorModel>(m, "SensorModel",
                          "The numbers of the sensing model (sensing/measurement.h): a range's spread "
                          "σ(d) = σ_m + σ0 d on LOS and NLOS links, σ0_b, ξ and the sensing range.")
      .def_property_readonly("model", [](const SensorModel& s) { return to_string(s.model); },
                             "'ranging', 'bearing' or 'hybrid'.")
      .def_property_readonly("noise", [](const SensorModel& s) { return to_string(s.noise); },
                             "'gaussian' or 'lognormal' (the ranging law).")
      .def_property_readonly("sigma0_los", [](const SensorModel& s) { return s.range_los.relative; },
                             "σ0 on LOS links [-]: the spread's part proportional to d (RSS's σ0 of eq. (11)).")
      .def_property_readonly("sigma0_nlos", [](const SensorModel& s) { return s.range_nlos.relative; },
                             "σ0 on NLOS links [-].")
      .def_property_readonly("sigma_m_los", [](const SensorModel& s) { return s.range_los.sigma_m; },
                             "σ_m on LOS links [m]: the spread's constant part (0 under the RSS law).")
      .def_property_readonly("sigma_m_nlos", [](const SensorModel& s) { return s.range_nlos.sigma_m; },
                             "σ_m on NLOS links [m].")
      .def_readonly("sigma_bearing_rad", &SensorModel::sigma_bearing_rad, "σ0_b [rad].")
      .def_readonly("xi", &SensorModel::xi, "ξ of the Fisher information (0 or 1).")
      .def_readonly("max_range_m", &SensorModel::max_range_m, "Sensing range [m] (inf: every pair measures).");
}

void bind_scenario(py::module_& m) {
  py::class_<Scenario>(m, "Scenario",
                       "A validated scenario (io/scenario.h, docs/scenario-format.md). Read-only: the world, the "
                       "swarm and, as dicts with the file's keys, the sensing, control and simulation blocks.")
      .def_readonly("name", &Scenario::name, "`name` (default: the file's stem).")
      .def_readonly("dimension", &Scenario::dimension, "D, 2 or 3.")
      .def_property_readonly("uav_count", &Scenario::uav_count, "N, the number of UAVs.")
      .def_readonly("user", &Scenario::user, "The user's (start) position in the world, a D-vector [m].")
      .def_readonly("start", &Scenario::start, "D × N start positions in the world, column i−1 UAV i [m].")
      .def_readonly("launch_known", &Scenario::launch_known,
                    "Whether start is a launch formation (False for a replay scenario's uavs.count: zeros).")
      .def_readonly("target", &Scenario::target, "D × N target formation in the relative frame [m].")
      .def_property_readonly("obstacles", [](const Scenario& s) { return boxes_to_list(s.obstacles); },
                             "The boxes, a list of (min, max) D-vectors in the world [m].")
      .def_property_readonly(
          "user_path",
          [](const Scenario& s) -> py::object {
            if (!s.user_path.moving()) return py::none();
            Points w(s.dimension, static_cast<Eigen::Index>(s.user_path.waypoints.size()));
            for (std::size_t k = 0; k < s.user_path.waypoints.size(); ++k)
              w.col(static_cast<Eigen::Index>(k)) = s.user_path.waypoints[k];
            py::dict d;
            d["path"] = w;
            d["speed"] = s.user_path.speed_mps;
            return d;
          },
          "A walking user's {'path': D × W waypoints, 'speed': v}; None for a static user.")
      .def_property_readonly("sensing", [](const Scenario& s) { return sensing_dict(s.sensing); },
                             "The `sensing` block as a dict (max_range_m None when unlimited).")
      .def_property_readonly("control", [](const Scenario& s) { return control_dict(s.control); },
                             "The `control` block as a dict.")
      .def_property_readonly("simulation", [](const Scenario& s) { return simulation_dict(s.simulation); },
                             "The `simulation` block as a dict.")
      .def_property_readonly("sensor_model", [](const Scenario& s) { return SensorModel::from(s.sensing); },
                             "The SensorModel of the `sensing` block.")
      .def_property_readonly("reference", [](const Scenario& s) { return s.reference; },
                             "The UAV of the file's lists numbered 1 (uavs.reference; with auto, the one it chose).")
      .def("with_user", &Scenario::with_user, py::arg("positions"),
           "D × (N+1): column 0 the user, columns 1..N the D × N `positions`.")
      .def("__repr__", [](const Scenario& s) {
        return "<skein.Scenario '" + s.name + "': " + std::to_string(s.uav_count()) + " UAVs, " +
               std::to_string(s.dimension) + "-D>";
      });
  m.def(
      "load_scenario",
      [](const std::filesystem::path& path, bool replay) {
        Scenario s = load_scenario(path, replay ? ScenarioUse::replay : ScenarioUse::flight);
        resolve_reference(s, path.string());
        return s;
      },
      py::arg("path"), py::arg("replay") = false,
      "Reads and validates a scenario file (YAML), `uavs.reference: auto` resolved. `replay`: read for a replay of "
      "logged measurements (uavs.count in place of uavs.start, no navigation rule checked; docs/scenario-format.md). "
      "Raises InputError naming the file, the key and what was expected.");
  m.def(
      "parse_scenario",
      [](const std::string& text, const std::string& source, bool replay) {
        Scenario s = parse_scenario(text, source, replay ? ScenarioUse::replay : ScenarioUse::flight);
        resolve_reference(s, source);
        return s;
      },
      py::arg("text"), py::arg("source") = "<string>", py::arg("replay") = false,
      "Reads and validates a scenario from YAML (or JSON) text, `uavs.reference: auto` resolved; `source` names it "
      "in errors. Raises InputError.");
}

}  // namespace

void bind_core(py::module_& m) {
  bind_errors(m);
  bind_frame(m);
  bind_sensor_model(m);
  bind_scenario(m);
}

}  // namespace skein::python
