// Python binding of the vehicle model: conversions and GIL release only.
#include <pybind11/eigen.h>
#include <pybind11/native_enum.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <sstream>
#include <stdexcept>
#include <string>

#include "bindings.hpp"
#include "supsafe/vehicle.hpp"

namespace py = pybind11;

namespace supsafe::bindings {
namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// One table drives the constructor, to_dict and repr so a new field cannot be forgotten in one.
struct Field {
  const char* name;
  double VehicleParams::*member;
};
constexpr Field kFields[] = {
    {"mu", &VehicleParams::mu},         {"C_Sf", &VehicleParams::C_Sf},
    {"C_Sr", &VehicleParams::C_Sr},     {"lf", &VehicleParams::lf},
    {"lr", &VehicleParams::lr},         {"h", &VehicleParams::h},
    {"m", &VehicleParams::m},           {"I", &VehicleParams::I},
    {"s_min", &VehicleParams::s_min},   {"s_max", &VehicleParams::s_max},
    {"sv_min", &VehicleParams::sv_min}, {"sv_max", &VehicleParams::sv_max},
    {"v_switch", &VehicleParams::v_switch}, {"a_max", &VehicleParams::a_max},
    {"v_min", &VehicleParams::v_min},   {"v_max", &VehicleParams::v_max},
    {"width", &VehicleParams::width},   {"length", &VehicleParams::length},
};

State to_state(const py::handle& obj) {
  DoubleArray a = DoubleArray::ensure(obj);
  if (!a) throw std::invalid_argument("supsafe: state must be an array of 7 floats");
  if (a.ndim() != 1 || a.shape(0) != 7) {
    std::ostringstream s;
    s << "supsafe: state must have shape (7,) [x, y, steer, speed, yaw, yaw_rate, slip], got shape (";
    for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
    s << (a.ndim() == 1 ? ",)" : ")");
    throw std::invalid_argument(s.str());
  }
  State x;
  for (int i = 0; i < 7; ++i) x[i] = a.data()[i];
  return x;
}

py::array_t<double> from_state(const State& x) {
  py::array_t<double> out(7);
  for (int i = 0; i < 7; ++i) out.mutable_data()[i] = x[i];
  return out;
}

py::dict params_to_dict(const VehicleParams& p) {
  py::dict d;
  for (const Field& f : kFields) d[f.name] = p.*(f.member);
  return d;
}

// Python's float repr: shortest text that round-trips.
std::string float_repr(double v) { return py::cast<std::string>(py::repr(py::float_(v))); }

std::string params_repr(const VehicleParams& p) {
  std::string s = "VehicleParams(";
  bool first = true;
  for (const Field& f : kFields) {
    s += (first ? "" : ", ") + std::string(f.name) + "=" + float_repr(p.*(f.member));
    first = false;
  }
  return s + ")";
}

void reset_vehicle(Vehicle& v, const py::handle& state, const py::handle& pending) {
  const State x = to_state(state);
  DoubleArray a = DoubleArray::ensure(pending);
  if (!a) throw std::invalid_argument("supsafe: pending_steer must be a float or an array of floats");
  if (a.ndim() == 0) {
    v.reset(x, *a.data());
    return;
  }
  if (a.ndim() != 1 || a.shape(0) != v.steer_delay_steps())
    throw std::invalid_argument("supsafe: pending_steer must be a float or have shape (" +
                                std::to_string(v.steer_delay_steps()) +
                                ",) (steer_delay_steps), oldest first");
  std::array<double, Vehicle::kMaxSteerDelay> buf{};
  for (int i = 0; i < v.steer_delay_steps(); ++i) buf[i] = a.data()[i];
  v.reset(x, buf);
}

py::array_t<double> rollout(Vehicle& v, const py::handle& actions_obj) {
  DoubleArray actions = DoubleArray::ensure(actions_obj);
  if (!actions || actions.ndim() != 2 || actions.shape(1) != 2)
    throw std::invalid_argument("supsafe: actions must be a float array of shape (N, 2) [steer, speed]");
  const py::ssize_t n = actions.shape(0);
  py::array_t<double> out({n, py::ssize_t{7}});
  const double* in = actions.data();
  double* o = out.mutable_data();
  {
    py::gil_scoped_release release;
    for (py::ssize_t k = 0; k < n; ++k) {
      v.step(in[2 * k], in[2 * k + 1]);
      const State& x = v.state();
      for (int i = 0; i < 7; ++i) o[7 * k + i] = x[i];
    }
  }
  return out;
}

}  // namespace

void bind_vehicle(py::module_& m) {
  m.attr("KINEMATIC_SPEED") = kKinematicSpeed;
  m.attr("MAX_STEER_DELAY") = Vehicle::kMaxSteerDelay;

  py::native_enum<Integrator>(m, "Integrator", "enum.Enum", "Integration scheme of one physics step.")
      .value("RK4", Integrator::RK4, "classical Runge-Kutta 4 (f1tenth_gym default)")
      .value("Euler", Integrator::Euler, "explicit Euler")
      .finalize();

  py::class_<VehicleParams> params(m, "VehicleParams",
                                   "Vehicle parameters (SI units); defaults are f1tenth_gym's.");
  params.def(py::init([](py::kwargs kw) {
               VehicleParams p;
               for (auto item : kw) {
                 const std::string key = py::cast<std::string>(item.first);
                 bool found = false;
                 for (const Field& f : kFields) {
                   if (key == f.name) {
                     p.*(f.member) = py::cast<double>(item.second);
                     found = true;
                     break;
                   }
                 }
                 if (!found)
                   throw py::type_error("supsafe: VehicleParams got an unexpected keyword argument '" +
                                        key + "'");
               }
               return p;
             }),
             "VehicleParams(**fields): every field defaults to f1tenth_gym's value. Not validated "
             "here; call validate() (Vehicle does).");
  for (const Field& f : kFields) {
    const auto member = f.member;
    params.def_property(
        f.name, [member](const VehicleParams& p) { return p.*member; },
        [member](VehicleParams& p, double v) { p.*member = v; });
  }
  params.def("validate", &VehicleParams::validate,
             "Raise ValueError naming the first parameter that is not finite or out of range.")
      .def("to_dict", &params_to_dict, "All fields as a {name: float} dict.")
      .def_static(
          "field_names",
          [] {
            py::list l;
            for (const Field& f : kFields) l.append(f.name);
            return l;
          },
          "Names of all fields, in declaration order.")
      .def("__repr__", &params_repr)
      .def("__eq__",
           [](const VehicleParams& a, const VehicleParams& b) {
             for (const Field& f : kFields)
               if (!(a.*(f.member) == b.*(f.member))) return false;
             return true;
           })
      .def("__copy__", [](const VehicleParams& p) { return p; })
      .def("__deepcopy__", [](const VehicleParams& p, py::dict) { return p; })
      .def(py::pickle([](const VehicleParams& p) { return params_to_dict(p); },
                      [](const py::dict& d) {
                        VehicleParams p;
                        for (const Field& f : kFields)
                          if (d.contains(f.name)) p.*(f.member) = py::cast<double>(d[f.name]);
                        return p;
                      }));
  params.attr("__hash__") = py::none();

  py::class_<ActuatorInput>(m, "ActuatorInput", "Actuator inputs: steering rate [rad/s], acceleration [m/s^2].")
      .def(py::init([](double sv, double a) { return ActuatorInput{sv, a}; }), py::arg("steer_rate"),
           py::arg("accel"))
      .def_readwrite("steer_rate", &ActuatorInput::steer_rate)
      .def_readwrite("accel", &ActuatorInput::accel)
      .def("__iter__",
           [](const ActuatorInput& u) { return py::iter(py::make_tuple(u.steer_rate, u.accel)); })
      .def("__repr__", [](const ActuatorInput& u) {
        return "ActuatorInput(steer_rate=" + float_repr(u.steer_rate) + ", accel=" + float_repr(u.accel) + ")";
      });

  m.def("constrain_steer_rate", &constrain_steer_rate, py::arg("steer"), py::arg("steer_rate"),
        py::arg("params") = VehicleParams(),
        "Steering rate after the limits: 0 at a steering limit moving outward, else clipped to "
        "[sv_min, sv_max].");
  m.def("constrain_accel", &constrain_accel, py::arg("speed"), py::arg("accel"),
        py::arg("params") = VehicleParams(),
        "Acceleration after the limits: 0 at v_min/v_max pushing outward, else clipped to "
        "[-a_max, a_max*v_switch/v (above v_switch) or a_max].");
  m.def(
      "dynamics",
      [](const py::handle& x, double sv, double a, const VehicleParams& p) {
        return from_state(dynamics(to_state(x), sv, a, p));
      },
      py::arg("state"), py::arg("steer_rate"), py::arg("accel"), py::arg("params") = VehicleParams(),
      "State derivative (7,) of the single-track model (kinematic below |v| < 0.5 m/s); the "
      "constraints are applied to the inputs first.");
  m.def(
      "actuator_input",
      [](double steer_cmd, double speed_cmd, const py::handle& x, const VehicleParams& p) {
        return actuator_input(steer_cmd, speed_cmd, to_state(x), p);
      },
      py::arg("steer_cmd"), py::arg("speed_cmd"), py::arg("state"), py::arg("params") = VehicleParams(),
      "Bang-bang steering rate and proportional acceleration for a (steering, speed) command. A "
      "non-finite command gives NaN inputs.");
  m.def(
      "integrate",
      [](const py::handle& x, const ActuatorInput& u, double dt, Integrator integ,
         const VehicleParams& p) { return from_state(integrate(to_state(x), u, dt, integ, p)); },
      py::arg("state"), py::arg("inputs"), py::arg("dt") = 0.01, py::arg("integrator") = Integrator::RK4,
      py::arg("params") = VehicleParams(),
      "One step of dt under constant actuator inputs; yaw wrapped into [0, 2pi) like f1tenth_gym.");

  py::class_<Vehicle>(m, "Vehicle",
                      "A car: 7-state single-track model plus the steering-command FIFO delay.\n\n"
                      "Non-finite commands never raise: NaN (or +-inf) commands make the state NaN "
                      "(a steering command after it leaves the FIFO).")
      .def(py::init<const VehicleParams&, Integrator, double, int>(), py::arg("params") = VehicleParams(),
           py::arg("integrator") = Integrator::RK4, py::arg("dt") = 0.01,
           py::arg("steer_delay_steps") = 2)
      .def("reset", &reset_vehicle, py::arg("state"), py::arg("pending_steer") = 0.0,
           "Set the state (7,) and the steering FIFO: a float fills it (f1tenth_gym: zeros), an array "
           "of shape (steer_delay_steps,) sets it, oldest (next applied) first.")
      .def("step", &Vehicle::step, py::arg("steer"), py::arg("speed"),
           "One physics step of dt under a (steering [rad], speed [m/s]) command.")
      .def("rollout", &rollout, py::arg("actions"),
           "Step once per row of actions (N, 2) [steer, speed]; returns the (N, 7) states after each "
           "step. Runs without the GIL.")
      .def_property_readonly("state", [](const Vehicle& v) { return from_state(v.state()); },
                             "Copy of the state (7,) [x, y, steer, speed, yaw, yaw_rate, slip].")
      .def_property_readonly(
          "pending_steer",
          [](const Vehicle& v) {
            py::array_t<double> out(v.steer_delay_steps());
            for (int i = 0; i < v.steer_delay_steps(); ++i) out.mutable_data()[i] = v.pending_steer()[i];
            return out;
          },
          "Steering commands still in the FIFO, oldest (next applied) first.")
      .def_property_readonly(
          "params", [](const Vehicle& v) { return v.params(); },
          "Copy of the parameters (they are fixed at construction, where they were validated).")
      .def_property_readonly("integrator", &Vehicle::integrator)
      .def_property_readonly("dt", &Vehicle::dt)
      .def_property_readonly("steer_delay_steps", &Vehicle::steer_delay_steps)
      .def("copy", [](const Vehicle& v) { return v; }, "An independent copy (state and FIFO).")
      .def("__copy__", [](const Vehicle& v) { return v; })
      .def("__deepcopy__", [](const Vehicle& v, py::dict) { return v; })
      .def("__repr__", [](const Vehicle& v) {
        return std::string("Vehicle(integrator=") +
               (v.integrator() == Integrator::RK4 ? "RK4" : "Euler") + ", dt=" + float_repr(v.dt()) +
               ", steer_delay_steps=" + std::to_string(v.steer_delay_steps()) + ")";
      });
}

}  // namespace supsafe::bindings
