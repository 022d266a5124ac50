#include "bindings.hpp"

namespace supsafe::bindings {
void bind_simulator(pybind11::module_& /*m*/) {}
}  // namespace supsafe::bindings
