// skein._skein: the compiled half of the Python package skein (docs/python.md).
#include "bindings.h"

PYBIND11_MODULE(_skein, m) {
  m.doc() = "skein: joint anchor-free localization and formation navigation of UAV swarms (docs/python.md).";
  m.attr("__version__") = SKEIN_VERSION;
  skein::python::bind_core(m);
  skein::python::bind_bounds(m);
  skein::python::bind_estimation(m);
  skein::python::bind_sim(m);
  skein::python::bind_sweep(m);
}
