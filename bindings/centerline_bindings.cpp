// Python binding of the closed centerline: numpy conversions, zero-copy views and GIL release only.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>

#include "bindings.hpp"
#include "supsafe/centerline.hpp"

namespace py = pybind11;

namespace supsafe::bindings {
namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

Eigen::MatrixX2d nx2_from(const py::handle& obj, const char* what) {
  DoubleArray a = DoubleArray::ensure(obj);
  if (!a) {
    PyErr_Clear();
    throw std::invalid_argument(std::string("supsafe: ") + what + " must be a numeric array of shape (N, 2)");
  }
  if (a.ndim() != 2 || a.shape(1) != 2) {
    std::ostringstream s;
    s << "supsafe: " << what << " must have shape (N, 2), got (";
    for (py::ssize_t d = 0; d < a.ndim(); ++d) s << (d ? ", " : "") << a.shape(d);
    s << (a.ndim() == 1 ? ",)" : ")");
    throw std::invalid_argument(s.str());
  }
  const auto n = a.shape(0);
  Eigen::MatrixX2d m(n, 2);
  auto r = a.unchecked<2>();
  for (py::ssize_t k = 0; k < n; ++k) {
    m(k, 0) = r(k, 0);
    m(k, 1) = r(k, 1);
  }
  return m;
}

/// Read-only numpy view of Eigen storage (column-major N×2, or a vector), kept alive by `owner`.
py::array view_nx2(const Eigen::MatrixX2d& m, py::handle owner) {
  py::array a(py::dtype::of<double>(), {static_cast<py::ssize_t>(m.rows()), py::ssize_t{2}},
              {static_cast<py::ssize_t>(sizeof(double)), static_cast<py::ssize_t>(sizeof(double) * m.rows())},
              m.data(), owner);
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

py::tuple projection_tuple(const CenterlineProjection& p) { return py::make_tuple(p.s, p.lateral, p.segment); }

}  // namespace

void bind_centerline(py::module_& m) {
  py::class_<Centerline, std::shared_ptr<Centerline>>(m, "Centerline", R"doc(
Closed centerline through ``points`` (N, 2) in driving order; the last point joins the first.
``half_widths`` (N, 2) holds optional (right, left) half-widths [m]. Lateral offsets are positive to
the left of the driving direction.)doc")
      .def(py::init([](const py::object& points, const py::object& half_widths) {
             const Eigen::MatrixX2d p = nx2_from(points, "points");
             const Eigen::MatrixX2d w = half_widths.is_none() ? Eigen::MatrixX2d() : nx2_from(half_widths, "half_widths");
             return std::make_shared<Centerline>(p, w);
           }),
           py::arg("points"), py::arg("half_widths") = py::none())
      .def("__len__", &Centerline::size)
      .def_property_readonly("size", &Centerline::size, "number of points (= segments)")
      .def_property_readonly("length", &Centerline::length, "closed length [m]")
      .def_property_readonly(
          "points", [](py::object self) { return view_nx2(self.cast<const Centerline&>().points(), self); },
          "read-only (N, 2) view of the points")
      .def_property_readonly(
          "half_widths",
          [](py::object self) { return view_nx2(self.cast<const Centerline&>().half_widths(), self); },
          "read-only (N, 2) view of the (right, left) half-widths; (0, 2) when none were given")
      .def_property_readonly(
          "arc_lengths",
          [](py::object self) {
            const auto& s = self.cast<const Centerline&>().arc_lengths();
            py::array a(py::dtype::of<double>(), {static_cast<py::ssize_t>(s.size())},
                        {static_cast<py::ssize_t>(sizeof(double))}, s.data(), self);
            a.attr("setflags")(py::arg("write") = false);
            return a;
          },
          "read-only (N,) view: arc length at each point, 0 at point 0")
      .def(
          "project", [](const Centerline& c, double x, double y) { return projection_tuple(c.project({x, y})); },
          py::arg("x"), py::arg("y"), "(s, lateral, segment) of the nearest point over all segments")
      .def(
          "project_local",
          [](const Centerline& c, double x, double y, int hint_segment, int window) {
            return projection_tuple(c.project_local({x, y}, hint_segment, window));
          },
          py::arg("x"), py::arg("y"), py::arg("hint_segment"), py::arg("window"),
          "(s, lateral, segment), searching only `window` segments either side of `hint_segment`")
      .def(
          "project_many",
          [](const Centerline& c, const py::object& pts) {
            const Eigen::MatrixX2d p = nx2_from(pts, "points");
            const auto n = static_cast<py::ssize_t>(p.rows());
            py::array_t<double> s(n), lat(n);
            py::array_t<int> seg(n);
            double* sp = s.mutable_data();
            double* lp = lat.mutable_data();
            int* gp = seg.mutable_data();
            {
              py::gil_scoped_release release;
              for (py::ssize_t k = 0; k < n; ++k) {
                const auto pr = c.project(p.row(k).transpose());
                sp[k] = pr.s;
                lp[k] = pr.lateral;
                gp[k] = pr.segment;
              }
            }
            return py::make_tuple(s, lat, seg);
          },
          py::arg("points"), "project each row of an (M, 2) array: arrays (s, lateral, segment)")
      .def(
          "point_at",
          [](const Centerline& c, double s) {
            const auto p = c.point_at(s);
            return py::make_tuple(p.x(), p.y());
          },
          py::arg("s"), "(x, y) at arc length s (wrapped into [0, length))")
      .def("heading_at", &Centerline::heading_at, py::arg("s"), "driving direction at arc length s [rad]")
      .def("forward_distance", &Centerline::forward_distance, py::arg("s0"), py::arg("s1"),
           "forward arc length from s0 to s1, in [0, length)")
      .def("__repr__", [](const Centerline& c) {
        std::ostringstream s;
        s << "Centerline(size=" << c.size() << ", length=" << c.length() << ")";
        return s.str();
      });
}

}  // namespace supsafe::bindings
