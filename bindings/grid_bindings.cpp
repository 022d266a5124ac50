#include "bindings.hpp"

namespace supsafe::bindings {
void bind_grid(pybind11::module_& /*m*/) {}
}  // namespace supsafe::bindings
