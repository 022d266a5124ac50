// Python binding of pure pursuit: conversions only.
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "supsafe/pure_pursuit.hpp"

namespace py = pybind11;

namespace supsafe::bindings {

void bind_pure_pursuit(py::module_& m) {
  py::class_<PurePursuitParams>(m, "PurePursuitParams", "Pure pursuit parameters (SI units).")
      .def(py::init([](double lookahead, double wheelbase, double max_steer, int search_window) {
             PurePursuitParams p{lookahead, wheelbase, max_steer, search_window};
             p.validate();
             return p;
           }),
           py::arg("lookahead") = 1.5, py::arg("wheelbase") = 0.33, py::arg("max_steer") = 0.4,
           py::arg("search_window") = 20)
      .def_readwrite("lookahead", &PurePursuitParams::lookahead, "target distance along the centerline [m]")
      .def_readwrite("wheelbase", &PurePursuitParams::wheelbase, "[m]")
      .def_readwrite("max_steer", &PurePursuitParams::max_steer, "steering clip [rad]")
      .def_readwrite("search_window", &PurePursuitParams::search_window,
                     "segments searched either side of the last foot point")
      .def("validate", &PurePursuitParams::validate)
      .def("__repr__", [](const PurePursuitParams& p) {
        return "PurePursuitParams(lookahead=" + std::to_string(p.lookahead) + ", wheelbase=" +
               std::to_string(p.wheelbase) + ", max_steer=" + std::to_string(p.max_steer) + ")";
      });

  py::class_<PurePursuit>(m, "PurePursuit",
                          "Pure pursuit on a closed centerline; one instance per car (it caches the foot point).")
      .def(py::init([](const std::shared_ptr<Centerline>& c, const PurePursuitParams& p) {
             if (!c) throw std::invalid_argument("supsafe: PurePursuit needs a Centerline");
             return PurePursuit(*c, p);
           }),
           py::arg("centerline"), py::arg("params") = PurePursuitParams())
      .def("steer", &PurePursuit::steer, py::arg("x"), py::arg("y"), py::arg("yaw"),
           "Steering command [rad] for a pose; 0 for a non-finite pose.")
      .def_property_readonly("params", &PurePursuit::params);
}

}  // namespace supsafe::bindings
