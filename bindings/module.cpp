#include "bindings.hpp"

PYBIND11_MODULE(_core, m) {
  m.doc() = "supsafe C++ core: vehicle model, grid, viability kernel, pure pursuit, supervisor, simulator";
  m.attr("__version__") = SUPSAFE_VERSION;  // CMake's PROJECT_VERSION
  supsafe::bindings::bind_vehicle(m);
  supsafe::bindings::bind_grid(m);
  supsafe::bindings::bind_centerline(m);
  supsafe::bindings::bind_kernel(m);
  supsafe::bindings::bind_pure_pursuit(m);
  supsafe::bindings::bind_supervisor(m);
  supsafe::bindings::bind_simulator(m);
}
