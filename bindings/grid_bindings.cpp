// Python binding of the occupancy grid: numpy conversions, zero-copy views and GIL release only.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cstring>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "bindings.hpp"
#include "supsafe/grid.hpp"

namespace py = pybind11;

namespace supsafe::bindings {
namespace {

using U8Array = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>;

/// A (ny, nx) bool/uint8 array -> j-major bytes. Other dtypes are refused rather than guessed at
/// (a float image would need a threshold, which belongs to the map loader).
std::vector<std::uint8_t> cells_from_array(const py::array& a, const char* what, int& nx, int& ny) {
  if (a.ndim() != 2) {
    throw std::invalid_argument(std::string("supsafe: ") + what + " must be a 2-D array of shape (ny, nx), got " +
                                std::to_string(a.ndim()) + " dimensions");
  }
  const char kind = a.dtype().kind();
  if (!(kind == 'b' || (kind == 'u' && a.itemsize() == 1))) {
    throw std::invalid_argument(std::string("supsafe: ") + what + " must have dtype bool or uint8, got " +
                                std::string(py::str(a.dtype())));
  }
  if (a.shape(0) > INT32_MAX || a.shape(1) > INT32_MAX) {
    throw std::invalid_argument(std::string("supsafe: ") + what + " is too large");
  }
  ny = static_cast<int>(a.shape(0));
  nx = static_cast<int>(a.shape(1));
  U8Array c = U8Array::ensure(a);  // bool -> uint8, and contiguous
  if (!c) throw py::error_already_set();
  return std::vector<std::uint8_t>(c.data(), c.data() + c.size());
}

GridOrigin origin_from(const py::handle& obj) {
  const auto bad = [&obj]() {
    return std::invalid_argument("supsafe: origin must be a sequence of 3 numbers (x, y, yaw), got " +
                                 std::string(py::repr(obj)));
  };
  if (!PySequence_Check(obj.ptr()) || py::isinstance<py::str>(obj) || py::len(obj) != 3) throw bad();
  const auto seq = py::reinterpret_borrow<py::sequence>(obj);
  try {
    return GridOrigin{seq[0].cast<double>(), seq[1].cast<double>(), seq[2].cast<double>()};
  } catch (const py::cast_error&) {
    throw bad();
  }
}

/// Read-only (ny, nx) numpy view of grid storage; `owner` (the Python grid) is kept alive as its base.
template <typename T>
py::array grid_view(const std::vector<T>& data, const OccupancyGrid& g, py::handle owner) {
  py::array a(py::dtype::of<T>(), {g.ny(), g.nx()},
              {static_cast<py::ssize_t>(sizeof(T)) * g.nx(), static_cast<py::ssize_t>(sizeof(T))},
              data.data(), owner);
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

py::tuple origin_tuple(const OccupancyGrid& g) {
  return py::make_tuple(g.origin().x, g.origin().y, g.origin().yaw);
}

}  // namespace

void bind_grid(py::module_& m) {
  py::class_<OccupancyGrid, std::shared_ptr<OccupancyGrid>>(m, "OccupancyGrid", R"doc(
Occupancy grid of a track with its world frame and Euclidean distance field.

``free`` is a (ny, nx) bool/uint8 array, non-zero where drivable; row j is the map's y index with
j = 0 at the origin (the bottom image row). ``resolution`` is metres per cell; ``origin`` is the
world pose (x, y, yaw) of cell (0, 0)'s lower-left corner, as in a map_server yaml.)doc")
      .def(py::init([](const py::array& free_cells, double resolution, const py::object& origin) {
             int nx = 0, ny = 0;
             auto cells = cells_from_array(free_cells, "free", nx, ny);
             const GridOrigin o = origin_from(origin);
             py::gil_scoped_release release;  // the EDT is the long part
             return std::make_shared<OccupancyGrid>(nx, ny, resolution, o, std::move(cells));
           }),
           py::arg("free"), py::arg("resolution"), py::arg("origin") = py::make_tuple(0.0, 0.0, 0.0))
      .def_property_readonly("nx", &OccupancyGrid::nx, "number of cells along the map x axis (columns)")
      .def_property_readonly("ny", &OccupancyGrid::ny, "number of cells along the map y axis (rows)")
      .def_property_readonly("shape", [](const OccupancyGrid& g) { return py::make_tuple(g.ny(), g.nx()); },
                             "(ny, nx), the shape of the array views")
      .def_property_readonly("resolution", &OccupancyGrid::resolution, "metres per cell")
      .def_property_readonly("origin", &origin_tuple, "(x, y, yaw) of cell (0, 0)'s lower-left corner")
      .def_property_readonly(
          "distance_field",
          [](py::object self) {
            const auto& g = self.cast<const OccupancyGrid&>();
            return grid_view(g.distance_field(), g, self);
          },
          "read-only float32 (ny, nx) view: metres from each cell centre to the nearest occupied one")
      .def_property_readonly(
          "free_cells",
          [](py::object self) {
            const auto& g = self.cast<const OccupancyGrid&>();
            return grid_view(g.free_cells(), g, self);
          },
          "read-only uint8 (ny, nx) view: 1 where drivable")
      .def_property_readonly("hash", &OccupancyGrid::hash,
                             "64-bit FNV-1a hash of sizes, resolution, origin and occupancy")
      .def("in_bounds", &OccupancyGrid::in_bounds, py::arg("i"), py::arg("j"))
      .def("is_free", &OccupancyGrid::is_free, py::arg("i"), py::arg("j"), "False outside the grid")
      .def(
          "world_to_cell",
          [](const OccupancyGrid& g, double x, double y) -> std::optional<std::pair<int, int>> {
            int i = 0, j = 0;
            if (!g.world_to_cell(x, y, i, j)) return std::nullopt;
            return std::make_pair(i, j);
          },
          py::arg("x"), py::arg("y"), "(i, j) of the cell holding world point (x, y), or None off the grid")
      .def(
          "cell_center",
          [](const OccupancyGrid& g, int i, int j) {
            const auto c = g.cell_center(i, j);
            return py::make_tuple(c.x(), c.y());
          },
          py::arg("i"), py::arg("j"), "world (x, y) of the centre of cell (i, j)")
      .def(
          "world_to_map",
          [](const OccupancyGrid& g, double x, double y) {
            const auto p = g.world_to_map(x, y);
            return py::make_tuple(p.x(), p.y());
          },
          py::arg("x"), py::arg("y"))
      .def(
          "map_to_world",
          [](const OccupancyGrid& g, double mx, double my) {
            const auto p = g.map_to_world(mx, my);
            return py::make_tuple(p.x(), p.y());
          },
          py::arg("mx"), py::arg("my"))
      .def("distance", &OccupancyGrid::distance, py::arg("x"), py::arg("y"),
           "distance-field value [m] of the cell holding (x, y); 0 off the grid")
      .def("__repr__",
           [](const OccupancyGrid& g) {
             std::ostringstream s;
             s << "OccupancyGrid(nx=" << g.nx() << ", ny=" << g.ny() << ", resolution=" << g.resolution()
               << ", origin=(" << g.origin().x << ", " << g.origin().y << ", " << g.origin().yaw
               << "), hash=0x" << std::hex << g.hash() << ")";
             return s.str();
           })
      .def(py::pickle(
          [](py::object self) {  // state: (free cells, resolution, origin); the EDT is recomputed
            const auto& g = self.cast<const OccupancyGrid&>();
            return py::make_tuple(grid_view(g.free_cells(), g, self).attr("copy")(), g.resolution(),
                                  origin_tuple(g));
          },
          [](const py::tuple& t) {
            if (t.size() != 3) throw std::runtime_error("supsafe: bad OccupancyGrid pickle state");
            int nx = 0, ny = 0;
            auto cells = cells_from_array(t[0].cast<py::array>(), "free", nx, ny);
            return std::make_shared<OccupancyGrid>(nx, ny, t[1].cast<double>(), origin_from(t[2]),
                                                   std::move(cells));
          }));

  m.def(
      "squared_distance_transform",
      [](const py::array& feature) {
        int nx = 0, ny = 0;
        auto cells = cells_from_array(feature, "feature", nx, ny);
        std::vector<float> out;
        {
          py::gil_scoped_release release;
          out = squared_distance_transform(nx, ny, cells);
        }
        py::array_t<float> a({ny, nx});
        std::memcpy(a.mutable_data(), out.data(), out.size() * sizeof(float));
        return a;
      },
      py::arg("feature"),
      "Exact squared EDT in cells² of a (ny, nx) bool/uint8 array: squared distance from each cell "
      "to the nearest non-zero one (+inf when there is none).");
}

}  // namespace supsafe::bindings
