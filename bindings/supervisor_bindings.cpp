#include "bindings.hpp"

namespace supsafe::bindings {
void bind_supervisor(pybind11::module_& /*m*/) {}
}  // namespace supsafe::bindings
