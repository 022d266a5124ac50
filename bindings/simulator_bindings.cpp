// Python binding of the LiDAR, collision tests and simulator: numpy conversions, status -> exception,
// GIL release around stepping. Conveniences (the gymnasium env, replay) live in python/supsafe.
#include <pybind11/eigen.h>
#include <pybind11/native_enum.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <sstream>
#include <stdexcept>
#include <string>

#include "bindings.hpp"
#include "supsafe/collision.hpp"
#include "supsafe/lidar.hpp"
#include "supsafe/simulator.hpp"

namespace py = pybind11;

namespace supsafe::bindings {
namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;
using IntArray = py::array_t<int, py::array::c_style | py::array::forcecast>;
using FloatArray = py::array_t<float, py::array::c_style>;

std::string shape_str(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
  s << (a.ndim() == 1 ? ",)" : ")");
  return s.str();
}

DoubleArray as_doubles(const py::handle& obj, const char* what) {
  DoubleArray a = DoubleArray::ensure(obj);
  if (!a) throw std::invalid_argument(std::string("supsafe: ") + what + " must be an array of floats");
  return a;
}

State to_state(const py::handle& obj) {
  DoubleArray a = as_doubles(obj, "state");
  if (a.ndim() != 1 || a.shape(0) != 7) {
    throw std::invalid_argument("supsafe: state must have shape (7,) [x, y, steer, speed, yaw, yaw_rate, slip], got " +
                                shape_str(a));
  }
  State x;
  for (int i = 0; i < 7; ++i) x[i] = a.data()[i];
  if (!x.allFinite()) throw std::invalid_argument("supsafe: state must be finite");
  return x;
}

/// None -> zeros; a float -> filled; a sequence -> the first entries (at most kMaxSteerDelay),
/// oldest (next applied) first, the rest filled with the last value.
Simulator::Pending to_pending(const py::handle& obj) {
  Simulator::Pending p;
  p.fill(0.0);
  if (obj.is_none()) return p;
  if (py::isinstance<py::float_>(obj) || py::isinstance<py::int_>(obj)) {
    p.fill(obj.cast<double>());
  } else {
    DoubleArray a = as_doubles(obj, "pending steering");
    if (a.ndim() != 1 || a.shape(0) > Vehicle::kMaxSteerDelay) {
      throw std::invalid_argument("supsafe: pending steering must be 1-D with at most " +
                                  std::to_string(Vehicle::kMaxSteerDelay) + " entries, got " + shape_str(a));
    }
    const auto n = static_cast<int>(a.shape(0));
    for (int k = 0; k < Vehicle::kMaxSteerDelay; ++k) p[k] = n ? a.data()[std::min(k, n - 1)] : 0.0;
  }
  for (double v : p) {
    if (!std::isfinite(v)) throw std::invalid_argument("supsafe: pending steering must be finite");
  }
  return p;
}

void check(StepStatus s, const char* what) {
  switch (s) {
    case StepStatus::Ok:
      return;
    case StepStatus::InvalidAction:
      throw std::invalid_argument(std::string("supsafe: ") + what + ": actions must be finite (no NaN or inf)");
    case StepStatus::InvalidCar:
      throw std::out_of_range(std::string("supsafe: ") + what + ": car index out of range");
    case StepStatus::InvalidArgument:
      throw std::invalid_argument(std::string("supsafe: ") + what +
                                  ": beam index outside the scan pattern or range scale not > 0");
  }
}

void check_car(const Simulator& sim, int car) {
  if (car < 0 || car >= sim.num_cars()) {
    throw std::out_of_range("supsafe: car " + std::to_string(car) + " out of range [0, " +
                            std::to_string(sim.num_cars()) + ")");
  }
}

const double* actions_ptr(const DoubleArray& a, const Simulator& sim) {
  const bool ok = (a.ndim() == 2 && a.shape(0) == sim.num_cars() && a.shape(1) == 2) ||
                  (sim.num_cars() == 1 && a.ndim() == 1 && a.shape(0) == 2);
  if (!ok) {
    throw std::invalid_argument("supsafe: actions must have shape (" + std::to_string(sim.num_cars()) +
                                ", 2) [steer, speed], got " + shape_str(a));
  }
  return a.data();
}

py::array_t<double> vec(const double* p, py::ssize_t n) {
  py::array_t<double> out(n);
  std::copy(p, p + n, out.mutable_data());
  return out;
}

IntArray beams_arg(const py::handle& obj) {
  IntArray b = IntArray::ensure(obj);
  if (!b || b.ndim() != 1) throw std::invalid_argument("supsafe: beams must be a 1-D array of beam indices");
  return b;
}

void write_info(const Simulator& sim, py::array_t<double, py::array::c_style> out);

/// Columns of Simulator.info_into, in order.
constexpr const char* kInfoColumns[] = {"x", "y", "steer", "speed", "yaw", "yaw_rate", "slip",
                                        "collision", "collided", "time", "s", "lateral", "progress",
                                        "laps", "last_lap_time", "steps"};
constexpr int kInfoWidth = sizeof(kInfoColumns) / sizeof(kInfoColumns[0]);

void write_info(const Simulator& sim, py::array_t<double, py::array::c_style> out) {
  if (out.ndim() != 2 || out.shape(0) != sim.num_cars() || out.shape(1) != kInfoWidth || !out.writeable()) {
    throw std::invalid_argument("supsafe: info buffer must be a writable float64 array of shape (" +
                                std::to_string(sim.num_cars()) + ", " + std::to_string(kInfoWidth) + ")");
  }
  double* o = out.mutable_data();
  for (int c = 0; c < sim.num_cars(); ++c, o += kInfoWidth) {
    const State& x = sim.vehicle(c).state();
    const CarStatus& st = sim.status(c);
    for (int i = 0; i < 7; ++i) o[i] = x[i];
    o[7] = st.collision;
    o[8] = st.collided;
    o[9] = st.time;
    o[10] = st.s;
    o[11] = st.lateral;
    o[12] = st.progress;
    o[13] = st.laps;
    o[14] = st.last_lap_time;
    o[15] = static_cast<double>(st.steps);
  }
}

using MaskArray = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>;

/// None -> nullptr (all cars); else num_cars flags (bool or uint8), kept alive in `keep`.
const std::uint8_t* active_ptr(const py::handle& obj, const Simulator& sim, MaskArray& keep) {
  if (obj.is_none()) return nullptr;
  keep = MaskArray::ensure(obj);
  if (!keep || keep.ndim() != 1 || keep.shape(0) != sim.num_cars()) {
    throw std::invalid_argument("supsafe: active must be " + std::to_string(sim.num_cars()) + " flags");
  }
  return keep.data();
}

FloatArray& obs_out(FloatArray& out, const Simulator& sim, py::ssize_t n) {
  if (out.ndim() != 2 || out.shape(0) != sim.num_cars() || out.shape(1) != n || !out.writeable()) {
    throw std::invalid_argument("supsafe: observation buffer must be a writable float32 array of shape (" +
                                std::to_string(sim.num_cars()) + ", " + std::to_string(n) + ")");
  }
  return out;
}

}  // namespace

void bind_simulator(py::module_& m) {
  py::native_enum<CollisionRule>(m, "CollisionRule", "enum.Enum", "Collision test applied after every physics step.")
      .value("Footprint", CollisionRule::Footprint, "the car's rectangle against the occupancy grid (default)")
      .value("TTC", CollisionRule::TTC, "f1tenth_gym's time-to-collision rule on the full scan")
      .value("Off", CollisionRule::Off, "never collide")
      .finalize();

  py::class_<LidarParams>(m, "LidarParams", "Scan pattern and ray-marching settings (defaults: f1tenth_gym's, noise off).")
      .def(py::init([](int num_beams, double fov, double max_range, double eps, int angle_table, double noise_std) {
             LidarParams p{num_beams, fov, max_range, eps, angle_table, noise_std};
             p.validate();
             return p;
           }),
           py::arg("num_beams") = 1080, py::arg("fov") = 4.7, py::arg("max_range") = 30.0, py::arg("eps") = 1e-4,
           py::arg("angle_table") = 0, py::arg("noise_std") = 0.0)
      .def_readwrite("num_beams", &LidarParams::num_beams)
      .def_readwrite("fov", &LidarParams::fov, "[rad]")
      .def_readwrite("max_range", &LidarParams::max_range, "[m]")
      .def_readwrite("eps", &LidarParams::eps, "[m]")
      .def_readwrite("angle_table", &LidarParams::angle_table,
                     "0: exact beam angles; 2000: f1tenth_gym's quantised angle table")
      .def_readwrite("noise_std", &LidarParams::noise_std, "[m]")
      .def("validate", &LidarParams::validate)
      .def("__repr__", [](const LidarParams& p) {
        std::ostringstream s;
        s << "LidarParams(num_beams=" << p.num_beams << ", fov=" << p.fov << ", max_range=" << p.max_range
          << ", eps=" << p.eps << ", angle_table=" << p.angle_table << ", noise_std=" << p.noise_std << ")";
        return s.str();
      });

  py::class_<Lidar>(m, "Lidar", "Ray-marching LiDAR over a grid's distance field (noise-free).")
      .def(py::init<const OccupancyGrid&, const LidarParams&>(), py::arg("grid"), py::arg("params") = LidarParams())
      .def_property_readonly("params", &Lidar::params)
      .def_property_readonly("num_beams", &Lidar::num_beams)
      .def("beam_angles", [](const Lidar& l) {
        py::array_t<double> a(l.num_beams());
        for (int b = 0; b < l.num_beams(); ++b) a.mutable_data()[b] = l.beam_angle(b);
        return a;
      }, "nominal beam angles relative to the heading [rad]")
      .def("range", &Lidar::range, py::arg("x"), py::arg("y"), py::arg("angle"),
           "range [m] from (x, y) along the world-frame angle")
      .def("scan", [](const Lidar& l, double x, double y, double yaw) {
        py::array_t<double> out(l.num_beams());
        double* o = out.mutable_data();
        {
          py::gil_scoped_release nogil;
          l.scan(x, y, yaw, o);
        }
        return out;
      }, py::arg("x"), py::arg("y"), py::arg("yaw"), "all beams from the pose [m]")
      .def("scan_beams", [](const Lidar& l, double x, double y, double yaw, const py::handle& beams) {
        IntArray b = beams_arg(beams);
        for (py::ssize_t k = 0; k < b.shape(0); ++k) {
          if (b.data()[k] < 0 || b.data()[k] >= l.num_beams()) {
            throw std::out_of_range("supsafe: beam index " + std::to_string(b.data()[k]) + " outside [0, " +
                                    std::to_string(l.num_beams()) + ")");
          }
        }
        py::array_t<double> out(b.shape(0));
        l.scan_beams(x, y, yaw, b.data(), static_cast<int>(b.shape(0)), out.mutable_data());
        return out;
      }, py::arg("x"), py::arg("y"), py::arg("yaw"), py::arg("beams"), "selected beams from the pose [m]");

  py::class_<FootprintCollision>(m, "FootprintCollision", "The car's rectangle against the occupancy grid.")
      .def(py::init<const OccupancyGrid&, double, double, double>(), py::arg("grid"), py::arg("length") = 0.58,
           py::arg("width") = 0.31, py::arg("margin") = 0.0)
      .def("collides", &FootprintCollision::collides, py::arg("x"), py::arg("y"), py::arg("yaw"))
      .def_property_readonly("length", &FootprintCollision::length)
      .def_property_readonly("width", &FootprintCollision::width);

  py::class_<TtcCollision>(m, "TtcCollision", "f1tenth_gym's time-to-collision rule.")
      .def(py::init<const LidarParams&, double, double, double>(), py::arg("lidar"), py::arg("half_width"),
           py::arg("half_length"), py::arg("threshold") = 0.005)
      .def("collides", [](const TtcCollision& t, const py::handle& scan, double speed) {
        DoubleArray s = as_doubles(scan, "scan");
        if (s.ndim() != 1 || s.shape(0) != t.num_beams()) {
          throw std::invalid_argument("supsafe: scan must have shape (" + std::to_string(t.num_beams()) + ",), got " +
                                      shape_str(s));
        }
        return t.collides(s.data(), speed);
      }, py::arg("scan"), py::arg("speed"))
      .def("box_distances", [](const TtcCollision& t) {
        py::array_t<double> a(t.num_beams());
        for (int i = 0; i < t.num_beams(); ++i) a.mutable_data()[i] = t.box_distance(i);
        return a;
      });

  py::class_<SimulatorConfig>(m, "SimulatorConfig", "Everything that fixes the simulator's behaviour.")
      .def(py::init<>())
      .def_readwrite("vehicle", &SimulatorConfig::vehicle)
      .def_readwrite("integrator", &SimulatorConfig::integrator)
      .def_readwrite("dt", &SimulatorConfig::dt, "[s]")
      .def_readwrite("steer_delay_steps", &SimulatorConfig::steer_delay_steps)
      .def_readwrite("lidar", &SimulatorConfig::lidar)
      .def_readwrite("collision", &SimulatorConfig::collision)
      .def_readwrite("footprint_margin", &SimulatorConfig::footprint_margin, "[m]")
      .def_readwrite("ttc_threshold", &SimulatorConfig::ttc_threshold, "[s]")
      .def_readwrite("ttc_half_length", &SimulatorConfig::ttc_half_length, "[m]; 0: (lf + lr) / 2")
      .def_readwrite("zero_state_on_collision", &SimulatorConfig::zero_state_on_collision)
      .def_readwrite("freeze_on_collision", &SimulatorConfig::freeze_on_collision)
      .def_readwrite("progress_window", &SimulatorConfig::progress_window)
      .def_readwrite("num_threads", &SimulatorConfig::num_threads)
      .def("validate", &SimulatorConfig::validate);

  py::class_<CarStatus>(m, "CarStatus", "Per-car bookkeeping (a copy; see Simulator.set_status).")
      .def(py::init<>())
      .def_readwrite("collision", &CarStatus::collision)
      .def_readwrite("collided", &CarStatus::collided)
      .def_readwrite("steps", &CarStatus::steps)
      .def_readwrite("time", &CarStatus::time, "[s]")
      .def_readwrite("s", &CarStatus::s, "[m]")
      .def_readwrite("lateral", &CarStatus::lateral, "[m]")
      .def_readwrite("segment", &CarStatus::segment)
      .def_readwrite("progress", &CarStatus::progress, "[m]")
      .def_readwrite("laps", &CarStatus::laps)
      .def_readwrite("lap_start_time", &CarStatus::lap_start_time, "[s]")
      .def_readwrite("last_lap_time", &CarStatus::last_lap_time, "[s]");

  py::class_<Simulator> sim(m, "Simulator", R"doc(
N cars on one map, stepped together (vehicle + actuators, collision, LiDAR on request, progress).
`actions` are (num_cars, 2) float64 [steer rad, speed m/s]. Errors raise ValueError/IndexError.)doc");
  sim.attr("INFO_COLUMNS") = py::cast(std::vector<std::string>(std::begin(kInfoColumns), std::end(kInfoColumns)));
  sim.def(py::init([](const OccupancyGrid& grid, const Centerline* centerline, const SimulatorConfig& config,
                      int num_cars, std::uint64_t seed) {
            return std::make_unique<Simulator>(grid, centerline, config, num_cars, seed);
          }),
          py::arg("grid"), py::arg("centerline") = nullptr, py::arg("config") = SimulatorConfig(),
          py::arg("num_cars") = 1, py::arg("seed") = 0)
      .def_property_readonly("num_cars", &Simulator::num_cars)
      .def_property_readonly("num_beams", [](const Simulator& s) { return s.lidar().num_beams(); })
      .def_property_readonly("config", &Simulator::config)
      .def_property_readonly("has_centerline", [](const Simulator& s) { return s.centerline() != nullptr; })
      .def_property_readonly("centerline_length",
                             [](const Simulator& s) { return s.centerline() ? s.centerline()->length() : 0.0; })
      .def("reset", [](Simulator& s, int car, const py::handle& state, const py::handle& pending) {
        check_car(s, car);
        check(s.reset(car, to_state(state), to_pending(pending)), "reset");
      }, py::arg("car"), py::arg("state"), py::arg("pending") = py::none(),
         "new episode: state (7,), FIFO contents (None: zeros; float; or sequence, next applied first)")
      .def("set_state", [](Simulator& s, int car, const py::handle& state, const py::handle& pending) {
        check_car(s, car);
        check(s.set_state(car, to_state(state), to_pending(pending)), "set_state");
      }, py::arg("car"), py::arg("state"), py::arg("pending") = py::none(),
         "overwrite state and FIFO, continuing the episode (time, laps, progress)")
      .def("seed", [](Simulator& s, int car, std::uint64_t seed) { check(s.seed(car, seed), "seed"); },
           py::arg("car"), py::arg("seed"))
      .def("set_status", [](Simulator& s, int car, const CarStatus& st) {
        check_car(s, car);
        check(s.set_status(car, st), "set_status");
      }, py::arg("car"), py::arg("status"))
      .def("rng_state", &Simulator::rng_state, py::arg("car"), "the car's noise-generator state (text)")
      .def("set_rng_state", &Simulator::set_rng_state, py::arg("car"), py::arg("state"))
      .def("step", [](Simulator& s, const py::handle& actions, int substeps, bool full_scan, const py::handle& active) {
        DoubleArray a = as_doubles(actions, "actions");
        const double* p = actions_ptr(a, s);
        MaskArray mask;
        const std::uint8_t* m = active_ptr(active, s, mask);
        StepStatus st;
        {
          py::gil_scoped_release nogil;
          st = s.step(p, substeps, full_scan, m);
        }
        check(st, "step");
      }, py::arg("actions"), py::arg("substeps") = 1, py::arg("full_scan") = false, py::arg("active") = py::none(),
         "advance every car (or those with a true `active` flag) `substeps` physics steps; full_scan keeps "
         "each step's full scan (last_scan)")
      .def("step_observe", [](Simulator& s, const py::handle& actions, int substeps, const IntArray& beams,
                              double range_scale, bool clip, FloatArray obs, py::array_t<double, py::array::c_style> info,
                              const py::handle& active) {
        // The env's whole step in one call: physics, observation, info row.
        DoubleArray a = as_doubles(actions, "actions");
        const double* p = actions_ptr(a, s);
        MaskArray mask;
        const std::uint8_t* m = active_ptr(active, s, mask);
        obs_out(obs, s, beams.shape(0));
        float* o = obs.mutable_data();
        StepStatus st, so;
        {
          py::gil_scoped_release nogil;
          st = s.step(p, substeps, false, m);
          so = st == StepStatus::Ok ? s.observe(beams.data(), static_cast<int>(beams.shape(0)), range_scale, clip, o)
                                    : st;
        }
        check(st, "step");
        check(so, "observe");
        write_info(s, info);
      }, py::arg("actions"), py::arg("substeps"), py::arg("beams"), py::arg("range_scale"), py::arg("clip"),
         py::arg("obs_out"), py::arg("info_out"), py::arg("active") = py::none())
      .def("observe", [](Simulator& s, const IntArray& beams, double range_scale, bool clip, FloatArray obs) {
        obs_out(obs, s, beams.shape(0));
        float* o = obs.mutable_data();
        StepStatus st;
        {
          py::gil_scoped_release nogil;
          st = s.observe(beams.data(), static_cast<int>(beams.shape(0)), range_scale, clip, o);
        }
        check(st, "observe");
      }, py::arg("beams"), py::arg("range_scale"), py::arg("clip"), py::arg("obs_out"),
         "beams of every car, range / range_scale (clipped to [0, 1]) into obs_out (num_cars, n) float32")
      .def("info_into", &write_info, py::arg("out"),
           "fill out (num_cars, len(INFO_COLUMNS)) float64 with state and status")
      .def("scan", [](Simulator& s, int car) {
        check_car(s, car);
        py::array_t<double> out(s.lidar().num_beams());
        double* o = out.mutable_data();
        {
          py::gil_scoped_release nogil;
          s.scan(car, o);
        }
        return out;
      }, py::arg("car"), "full scan of the car now, noise included [m]")
      .def("scan_beams", [](Simulator& s, int car, const py::handle& beams) {
        check_car(s, car);
        IntArray b = beams_arg(beams);
        py::array_t<double> out(b.shape(0));
        check(s.scan_beams(car, b.data(), static_cast<int>(b.shape(0)), out.mutable_data()), "scan_beams");
        return out;
      }, py::arg("car"), py::arg("beams"))
      .def("last_scan", [](const Simulator& s, int car) {
        check_car(s, car);
        return vec(s.last_scan(car), s.lidar().num_beams());
      }, py::arg("car"), "copy of the full scan kept by the latest scanning step [m]")
      .def("state", [](const Simulator& s, int car) {
        check_car(s, car);
        return vec(s.vehicle(car).state().data(), 7);
      }, py::arg("car"), "state (7,) [x, y, steer, speed, yaw, yaw_rate, slip]")
      .def("pending_steer", [](const Simulator& s, int car) {
        check_car(s, car);
        return vec(s.vehicle(car).pending_steer().data(), s.vehicle(car).steer_delay_steps());
      }, py::arg("car"), "steering commands still in the FIFO, next applied first")
      .def("status", [](const Simulator& s, int car) {
        check_car(s, car);
        return s.status(car);
      }, py::arg("car"))
      .def("collides_at", [](const Simulator& s, double x, double y, double yaw) {
        return s.footprint().collides(x, y, yaw);
      }, py::arg("x"), py::arg("y"), py::arg("yaw"), "footprint test of a pose (independent of the rule)");
}

}  // namespace supsafe::bindings
