#include "bindings.hpp"

namespace supsafe::bindings {
void bind_kernel(pybind11::module_& /*m*/) {}
}  // namespace supsafe::bindings
