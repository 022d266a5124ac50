#include "bindings.hpp"

namespace supsafe::bindings {
void bind_centerline(pybind11::module_& /*m*/) {}
}  // namespace supsafe::bindings
