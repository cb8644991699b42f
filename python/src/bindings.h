#pragma once
// The pieces of the Python module skein._skein (module.cpp): one bind_X per concept, each in
// its own file, and the conversions they share.
//
// Arrays: a D × M set of positions (skein::Points) is a float64 numpy array of shape (D, M),
// column 0 the user. A C++ parameter `const Points&` needs an owned Eigen matrix, so pybind11
// copies the array into one (O(D·M)); a parameter `Eigen::Ref<const …>` maps a Fortran-ordered
// float64 array without a copy. Results are returned by value (moved into numpy: no copy) or,
// for the members of an immutable result object, as read-only views that keep it alive.
#include <pybind11/eigen.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>
#include <vector>

#include "skein/bounds/crlb.h"
#include "skein/core/geometry.h"
#include "skein/estimation/estimator.h"
#include "skein/io/readings.h"
#include "skein/sensing/measurement.h"
#include "skein/sim/simulator.h"

namespace skein::python {

namespace py = pybind11;

void bind_core(py::module_& m);        // errors, geometry, frames, Scenario (core.cpp)
void bind_bounds(py::module_& m);      // the anchor-free CRLB (bounds.cpp)
void bind_estimation(py::module_& m);  // Estimator, EKF, ML, the snapshot localizer, logs (estimation.cpp)
void bind_sim(py::module_& m);         // Controller, ClosedLoop, simulate (sim.cpp)
void bind_sweep(py::module_& m);       // sweep files, trials as records, Dask's unit of work (sweep.cpp)

/// simulate()'s result with its summary (the CLI's summary.json, parsed): skein.SimulationResult.
struct Simulation {
  SimulationResult result;
  py::object summary;
};
/// A LinearSolver by name: 'automatic', 'dense' or 'sparse' (ValueError otherwise).
LinearSolver linear_solver(const std::string& name);

/// The Python result of a simulation of `scenario` (takes the GIL's json module).
Simulation make_simulation(const Scenario& scenario, SimulationResult result);

/// Links from an (L, 2) integer array of node pairs i < j and an optional length-L LOS array
/// (all LOS when absent). ValueError on a wrong shape.
std::vector<Link> links_from_arrays(const py::object& pairs, const py::object& los);
/// Boxes from a sequence of (min, max) pairs of D-vectors.
std::vector<Box> boxes_from(const py::object& obstacles);
/// The boxes as a list of (min, max) numpy pairs.
py::list boxes_to_list(const std::vector<Box>& boxes);
/// An Estimator for a C++ owner (ClosedLoop, simulate) that forwards to the skein.Estimator
/// `estimator` (a bound C++ one or a Python subclass) and keeps it alive; null for None.
std::unique_ptr<Estimator> borrow_estimator(py::object estimator);
/// The owned copy of an EstimatorInput that Python estimators receive.
Epoch epoch_of(const EstimatorInput& in);

}  // namespace skein::python
