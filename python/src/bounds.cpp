// The anchor-free CRLB (bounds/crlb.h) and the measurement graph (sensing/measurement.h).
#include <cmath>
#include <limits>
#include <string>

#include "bindings.h"
#include "skein/bounds/crlb.h"
#include "skein/core/frame.h"
#include "skein/io/scenario.h"

namespace skein::python {

namespace {

}  // namespace

LinearSolver linear_solver(const std::string& s) {
  if (s == "automatic") return LinearSolver::automatic;
  if (s == "dense") return LinearSolver::dense;
  if (s == "sparse") return LinearSolver::sparse;
  throw py::value_error("solver: 'automatic', 'dense' or 'sparse' expected, got '" + s + "'");
}

namespace {

CrlbOptions crlb_options(const std::string& solver, double sigma_max_m, double confidence_scale) {
  CrlbOptions o;
  o.solver = linear_solver(solver);
  o.sigma_max_m = sigma_max_m;
  o.confidence_scale = confidence_scale;
  return o;
}

/// (links, los) as two arrays: (L, 2) int64 node pairs and L booleans.
py::tuple links_to_arrays(const std::vector<Link>& links) {
  py::array_t<long> pairs({static_cast<py::ssize_t>(links.size()), py::ssize_t{2}});
  py::array_t<bool> los(static_cast<py::ssize_t>(links.size()));
  auto p = pairs.mutable_unchecked<2>();
  auto f = los.mutable_unchecked<1>();
  for (std::size_t l = 0; l < links.size(); ++l) {
    const auto r = static_cast<py::ssize_t>(l);
    p(r, 0) = links[l].i;
    p(r, 1) = links[l].j;
    f(r) = links[l].los;
  }
  return py::make_tuple(pairs, los);
}

/// A (count, D, D) array from one D × D matrix per entry.
template <typename F>
py::array_t<double> stack(std::size_t count, Eigen::Index d, F matrix) {
  py::array_t<double> out({static_cast<py::ssize_t>(count), static_cast<py::ssize_t>(d), static_cast<py::ssize_t>(d)});
  auto o = out.mutable_unchecked<3>();
  for (std::size_t n = 0; n < count; ++n) {
    const Eigen::MatrixXd& a = matrix(n);
    for (Eigen::Index r = 0; r < d; ++r)
      for (Eigen::Index c = 0; c < d; ++c) o(static_cast<py::ssize_t>(n), r, c) = a(r, c);
  }
  return out;
}

Eigen::Index dimension_of(const CrlbResult& r) { return r.uavs.empty() ? 0 : r.uavs.front().position.size(); }

template <typename F>
Eigen::VectorXd per_uav(const CrlbResult& r, F value) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(r.uavs.size()));
  for (std::size_t n = 0; n < r.uavs.size(); ++n) v[static_cast<Eigen::Index>(n)] = value(r.uavs[n]);
  return v;
}

void bind_result(py::module_& m) {
  py::class_<CrlbResult>(m, "CrlbResult",
                         "The anchor-free CRLB (bounds/crlb.h) of the unknown UAVs 2..N (N_u of them), id order. "
                         "Arrays are built when read.")
      .def_readonly("rmse_m", &CrlbResult::rmse_m, "√(tr κ / N_u) [m] (eq. (17)).")
      .def_readonly("unobservable", &CrlbResult::unobservable, "Ids of the UAVs the links cannot fix.")
      .def_readonly("positive_definite", &CrlbResult::positive_definite, "J positive definite (no flooring).")
      .def_readonly("floored_eigenvalues", &CrlbResult::floored_eigenvalues, "Eigenvalues of J floored at 1/σ_max².")
      .def_readonly("skipped_links", &CrlbResult::skipped_links, "Links between coincident nodes.")
      .def_readonly("parameters", &CrlbResult::parameters, "Length of θ.")
      .def_readonly("components", &CrlbResult::components, "Connected components of the measurement graph.")
      .def_readonly("sparse", &CrlbResult::sparse, "Computed by the sparse path.")
      .def_property_readonly(
          "ids",
          [](const CrlbResult& r) {
            Eigen::Matrix<long, Eigen::Dynamic, 1> ids(static_cast<Eigen::Index>(r.uavs.size()));
            for (std::size_t n = 0; n < r.uavs.size(); ++n) ids[static_cast<Eigen::Index>(n)] = r.uavs[n].id;
            return ids;
          },
          "UAV numbers 2..N, shape (N_u,).")
      .def_property_readonly(
          "positions",
          [](const CrlbResult& r) {
            Points p(dimension_of(r), static_cast<Eigen::Index>(r.uavs.size()));
            for (std::size_t n = 0; n < r.uavs.size(); ++n) p.col(static_cast<Eigen::Index>(n)) = r.uavs[n].position;
            return p;
          },
          "D × N_u positions in the relative frame [m].")
      .def_property_readonly(
          "covariance",
          [](const CrlbResult& r) { return stack(r.uavs.size(), dimension_of(r), [&](std::size_t n) -> const Eigen::MatrixXd& { return r.uavs[n].covariance; }); },
          "κ_i per UAV, shape (N_u, D, D) [m²] (zero rows for gauge-fixed coordinates).")
      .def_property_readonly(
          "axes",
          [](const CrlbResult& r) { return stack(r.uavs.size(), dimension_of(r), [&](std::size_t n) -> const Eigen::MatrixXd& { return r.uavs[n].ellipse.axes; }); },
          "Ellipse directions per UAV, shape (N_u, D, D): [n][:, k] the unit direction of semi_axes[n, k].")
      .def_property_readonly(
          "semi_axes",
          [](const CrlbResult& r) {
            Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> a(static_cast<Eigen::Index>(r.uavs.size()), dimension_of(r));
            for (std::size_t n = 0; n < r.uavs.size(); ++n) a.row(static_cast<Eigen::Index>(n)) = r.uavs[n].ellipse.semi_axes_m.transpose();
            return a;
          },
          "Ellipse (ellipsoid) semi-axes per UAV, largest first, shape (N_u, D) [m].")
      .def_property_readonly("semi_major_m", [](const CrlbResult& r) { return per_uav(r, [](const UavBound& b) { return b.ellipse.semi_major_m; }); },
                             "Largest semi-axis per UAV, shape (N_u,) [m].")
      .def_property_readonly("semi_minor_m", [](const CrlbResult& r) { return per_uav(r, [](const UavBound& b) { return b.ellipse.semi_minor_m; }); },
                             "Smallest semi-axis per UAV, shape (N_u,) [m].")
      .def_property_readonly("angle_deg", [](const CrlbResult& r) { return per_uav(r, [](const UavBound& b) { return b.ellipse.angle_deg; }); },
                             "Major axis from +x in (−90, 90] per UAV (of the xy-projection in 3-D), shape (N_u,) [deg].")
      .def_property_readonly(
          "observable",
          [](const CrlbResult& r) {
            Eigen::Array<bool, Eigen::Dynamic, 1> o(static_cast<Eigen::Index>(r.uavs.size()));
            for (std::size_t n = 0; n < r.uavs.size(); ++n) o[static_cast<Eigen::Index>(n)] = r.uavs[n].observable;
            return o;
          },
          "Whether each UAV is fixed by the links, shape (N_u,).")
      .def("__repr__", [](const CrlbResult& r) {
        return "<skein.CrlbResult rmse_m=" + std::to_string(r.rmse_m) + ", " + std::to_string(r.uavs.size()) +
               " unknown UAVs>";
      });
}

}  // namespace

void bind_bounds(py::module_& m) {
  m.def(
      "all_links",
      [](const Points& nodes, const py::object& obstacles) { return links_to_arrays(all_links(nodes, boxes_from(obstacles))); },
      py::arg("nodes"), py::arg("obstacles") = py::none(),
      "Every pair i < j of the D × M nodes with its LOS flag against the boxes: (pairs (L, 2), los (L,)).");
  m.def(
      "links_within",
      [](const Points& nodes, const py::object& obstacles, double max_range_m) {
        return links_to_arrays(links_within(nodes, boxes_from(obstacles), max_range_m));
      },
      py::arg("nodes"), py::arg("obstacles") = py::none(), py::arg("max_range_m") = std::numeric_limits<double>::infinity(),
      "The pairs i < j within max_range_m with their LOS flags: (pairs (L, 2), los (L,)), sorted by (i, j).");
  bind_result(m);
  m.def(
      "crlb",
      [](const Points& nodes, const py::object& links, const SensorModel& model, const py::object& los,
         const std::string& solver, double sigma_max_m, double confidence_scale) {
        const std::vector<Link> l = links_from_arrays(links, los);
        return anchor_free_crlb(nodes, l, model, crlb_options(solver, sigma_max_m, confidence_scale));
      },
      py::arg("nodes"), py::arg("links"), py::arg("model"), py::kw_only(), py::arg("los") = py::none(),
      py::arg("solver") = "automatic", py::arg("sigma_max_m") = CrlbOptions{}.sigma_max_m,
      py::arg("confidence_scale") = CrlbOptions{}.confidence_scale,
      "The anchor-free CRLB (anchor_free_crlb) at D × M `nodes` in the relative frame (column 0 the user, 1 UAV "
      "1) for the (L, 2) node pairs `links` (i < j) with their LOS flags `los` (all LOS when None) and a "
      "SensorModel. solver: 'automatic', 'dense' or 'sparse'.");
  m.def(
      "heading_bound",
      [](const Points& nodes, const py::object& links, const SensorModel& model, const py::object& los,
         const std::string& solver) {
        return heading_bound_rad(nodes, links_from_arrays(links, los), model,
                                 crlb_options(solver, CrlbOptions{}.sigma_max_m, 1.0));
      },
      py::arg("nodes"), py::arg("links"), py::arg("model"), py::kw_only(), py::arg("los") = py::none(),
      py::arg("solver") = "automatic",
      "The bound on the frame's heading (heading_bound_rad) [rad]: √(vᵀ J⁻¹ v) / vᵀv, v the turn of UAVs 2..N "
      "about the user; inf where J is not positive definite. Arguments as crlb().");
  m.def(
      "scenario_crlb",
      [](const Scenario& s, const py::object& positions, const std::string& solver, double sigma_max_m,
         double confidence_scale) {
        const Points world = s.with_user(positions.is_none() ? s.start : py::cast<Points>(positions));
        const auto frame = relative_frame(world);
        if (!frame)
          throw InputError(s.name, "uavs.start",
                           "the relative frame is undefined: UAV 1 on the user (or, in 3-D, UAV 2 on the user–UAV 1 line)");
        const auto links = links_within(world, s.obstacles, s.sensing.max_range_m);
        return anchor_free_crlb(frame->to_relative(world), links, SensorModel::from(s.sensing),
                                crlb_options(solver, sigma_max_m, confidence_scale));
      },
      py::arg("scenario"), py::arg("positions") = py::none(), py::kw_only(), py::arg("solver") = "automatic",
      py::arg("sigma_max_m") = CrlbOptions{}.sigma_max_m, py::arg("confidence_scale") = CrlbOptions{}.confidence_scale,
      "The CRLB of `skein crlb`: the scenario's UAVs at D × N world `positions` (default its start) with the "
      "user, the links within its sensing range and their LOS against its obstacles, in their relative frame.");
}

}  // namespace skein::python
