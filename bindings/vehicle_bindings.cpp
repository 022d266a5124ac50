#include "bindings.hpp"

namespace supsafe::bindings {
void bind_vehicle(pybind11::module_& /*m*/) {}
}  // namespace supsafe::bindings
