#pragma once
// One function per concept; module.cpp calls them in dependency order.
#include <pybind11/pybind11.h>

namespace supsafe::bindings {
void bind_vehicle(pybind11::module_& m);
void bind_grid(pybind11::module_& m);
void bind_centerline(pybind11::module_& m);
void bind_kernel(pybind11::module_& m);
void bind_pure_pursuit(pybind11::module_& m);
void bind_supervisor(pybind11::module_& m);
void bind_simulator(pybind11::module_& m);
}  // namespace supsafe::bindings
