#include "bindings.hpp"

namespace supsafe::bindings {
void bind_pure_pursuit(pybind11::module_& /*m*/) {}
}  // namespace supsafe::bindings
