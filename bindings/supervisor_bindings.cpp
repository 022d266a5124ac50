// Python binding of the supervisor: conversions only; the check itself runs in C++.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <optional>

#include <memory>
#include <stdexcept>
#include <string>

#include "bindings.hpp"
#include "latency.hpp"
#include "supsafe/supervisor.hpp"

namespace py = pybind11;

namespace supsafe::bindings {
namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

State state_from(const DoubleArray& a) {
  if (a.ndim() != 1 || a.shape(0) != 7)
    throw std::invalid_argument("supsafe: state must have shape (7,): [x, y, steer, speed, yaw, yaw_rate, slip]");
  const double* p = a.data();
  State s;
  for (int k = 0; k < 7; ++k) s[k] = p[k];
  return s;
}

}  // namespace

void bind_supervisor(py::module_& m) {
  py::enum_<SupervisorStatus>(m, "SupervisorStatus")
      .value("SAFE", SupervisorStatus::Safe, "the agent's action is applied exactly as given")
      .value("INTERVENED", SupervisorStatus::Intervened,
             "something else is applied: the agent's action clamped (fallback CLAMPED) or a checked safe fallback")
      .value("NO_SAFE_ACTION", SupervisorStatus::NoSafeAction, "nothing passed the check: stop commanded")
      .value("INVALID_INPUT", SupervisorStatus::InvalidInput, "NaN or infinite state, steer or speed: stop commanded");
  py::enum_<Fallback>(m, "Fallback")
      .value("NONE", Fallback::None)
      .value("PURE_PURSUIT", Fallback::PurePursuit)
      .value("NEAREST_MODE", Fallback::NearestMode)
      .value("CONTINUE", Fallback::Continue)
      .value("STOP", Fallback::Stop)
      .value("CLAMPED", Fallback::Clamped);

  py::class_<Decision>(m, "Decision", "What the supervisor applies for the next planner period.")
      .def_property_readonly("steer", [](const Decision& d) { return d.applied.steer; }, "applied steering [rad]")
      .def_property_readonly("speed", [](const Decision& d) { return d.applied.speed; }, "applied speed [m/s]")
      .def_readonly("status", &Decision::status)
      .def_readonly("fallback", &Decision::fallback)
      .def_readonly("mode", &Decision::mode, "kernel mode index for NEAREST_MODE, else -1")
      .def_property_readonly("intervened", [](const Decision& d) { return d.status != SupervisorStatus::Safe; },
                             "True whenever the applied action is not exactly the agent's")
      .def("__repr__", [](const Decision& d) {
        return "Decision(steer=" + std::to_string(d.applied.steer) + ", speed=" + std::to_string(d.applied.speed) +
               ", status=" + to_string(d.status) + ", fallback=" + to_string(d.fallback) + ")";
      });

  py::class_<SupervisorParams>(m, "SupervisorParams", R"doc(
How an action is checked: held for ``horizon`` seconds through the vehicle and actuator model at
the kernel's speed, drivable after every physics step (when ``check_drivable_each_step``) and inside
the kernel at each of ``kernel_check_times``. ``SupervisorParams.for_kernel(kernel.params)`` gives
the check matching the kernel's profile.)doc")
      .def(py::init<>())
      .def_static("for_kernel", &SupervisorParams::for_kernel, py::arg("kernel_params"))
      .def_readwrite("period", &SupervisorParams::period, "how long one decision is applied [s]")
      .def_readwrite("horizon", &SupervisorParams::horizon, "agent-check rollout [s]")
      .def_readwrite("mode_horizon", &SupervisorParams::mode_horizon, "mode-check rollout [s]")
      .def_readwrite("kernel_check_times", &SupervisorParams::kernel_check_times, "[s]")
      .def_readwrite("check_drivable_each_step", &SupervisorParams::check_drivable_each_step)
      .def_readwrite("integrator", &SupervisorParams::integrator)
      .def_readwrite("dt", &SupervisorParams::dt, "[s]")
      .def_readwrite("steer_delay_steps", &SupervisorParams::steer_delay_steps)
      .def_readwrite("pure_pursuit", &SupervisorParams::pure_pursuit)
      .def("validate", &SupervisorParams::validate);

  py::class_<Supervisor>(m, "Supervisor", R"doc(
Safety supervisor over a viability kernel with pure pursuit on ``centerline`` as first fallback.
``supervise`` never raises: a non-finite state or action gives INVALID_INPUT and a stop; an action
outside what the check certifies (steering beyond ±max_steer; a speed other than the kernel's for a
constant-speed kernel, outside [0, top speed] for a speed kernel) is checked as clamped and reported
INTERVENED with fallback CLAMPED.)doc")
      .def(py::init([](std::shared_ptr<ViabilityKernel> kernel, const std::shared_ptr<Centerline>& centerline,
                       const py::object& params) {
             if (!kernel) throw std::invalid_argument("supsafe: Supervisor needs a kernel");
             if (!centerline) throw std::invalid_argument("supsafe: Supervisor needs a centerline");
             if (params.is_none()) return Supervisor(kernel, *centerline);
             return Supervisor(kernel, *centerline, params.cast<SupervisorParams>());
           }),
           py::arg("kernel"), py::arg("centerline"), py::arg("params") = py::none())
      .def(
          "supervise",
          [](Supervisor& s, const DoubleArray& state, double steer, double speed) {
            return s.supervise(state_from(state), {steer, speed});
          },
          py::arg("state"), py::arg("steer"), py::arg("speed"),
          "Check the agent's (steer, speed) from the 7-D state; returns the Decision to apply.")
      .def(
          "is_action_safe",
          [](const Supervisor& s, const DoubleArray& state, double steer, double pending_steer,
             std::optional<double> speed) {
            return s.is_action_safe(state_from(state), {steer, speed.value_or(s.kernel().params().speed)},
                                    pending_steer);
          },
          py::arg("state"), py::arg("steer"), py::arg("pending_steer"), py::arg("speed") = py::none(),
          "The agent check alone, with `pending_steer` in the actuator FIFO (speed: default the kernel's top).")
      .def(
          "is_mode_safe",
          [](const Supervisor& s, const DoubleArray& state, double steer, double pending_steer,
             std::optional<double> speed) {
            return s.is_mode_safe(state_from(state), steer, speed.value_or(s.kernel().params().speed), pending_steer);
          },
          py::arg("state"), py::arg("steer"), py::arg("pending_steer"), py::arg("speed") = py::none(),
          "The mode check alone: (steer, speed) held for the kernel's transition.")
      .def("reset", &Supervisor::reset, py::arg("pending_steer") = 0.0,
           "Forget history: the actuator FIFO is assumed to hold `pending_steer`.")
      .def_property("pending_steer", &Supervisor::pending_steer, &Supervisor::set_pending_steer)
      .def_property_readonly("params", &Supervisor::params)
      .def_property_readonly("speed", [](const Supervisor& s) { return s.kernel().params().speed; },
                             "the kernel's speed: the one certified (constant speed) or the top one [m/s]")
      .def_property_readonly("speed_modes", [](const Supervisor& s) { return s.kernel().params().speeds > 1; },
                             "True when the kernel has speed modes: the agent's speed is checked as given");

  m.def(
      "time_supervisor",
      [](Supervisor& sup, const DoubleArray& states, const DoubleArray& actions, std::size_t calls) {
        if (states.ndim() != 2 || states.shape(1) != 7 || states.shape(0) == 0)
          throw std::invalid_argument("supsafe: states must have shape (N, 7), N > 0");
        if (actions.ndim() != 2 || (actions.shape(1) != 2 && actions.shape(1) != 3) ||
            actions.shape(0) != states.shape(0))
          throw std::invalid_argument("supsafe: actions must have shape (N, 2) or (N, 3) matching states");
        const auto cols = static_cast<std::size_t>(actions.shape(1));
        const auto n = static_cast<std::size_t>(states.shape(0));
        const double* S = states.data();
        const double* A = actions.data();
        LatencySummary summary;
        std::size_t intervened = 0;
        {
          py::gil_scoped_release release;
          summary = measure_latency(calls, [&](std::size_t k) {
            const std::size_t r = k % n;
            State s;
            for (int c = 0; c < 7; ++c) s[c] = S[r * 7 + c];
            const double* a = A + r * cols;
            sup.reset(cols == 3 ? a[2] : a[0]);  // the command still in the actuator FIFO
            intervened += sup.supervise(s, {a[0], a[1]}).status != SupervisorStatus::Safe;
          });
        }
        py::dict out;
        out["calls"] = summary.calls;
        out["median_us"] = summary.median_us;
        out["p99_us"] = summary.p99_us;
        out["max_us"] = summary.max_us;
        out["mean_us"] = summary.mean_us;
        out["intervened"] = intervened;
        return out;
      },
      py::arg("supervisor"), py::arg("states"), py::arg("actions"), py::arg("calls") = 1000000,
      "Benchmark: time `calls` supervise() calls in C++ (GIL released), cycling through the inputs;\n"
      "actions are (steer, speed[, pending steer]) rows.");
}

}  // namespace supsafe::bindings
