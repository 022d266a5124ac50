// libFuzzer target: the centerline csv reader (load_centerline_csv) and, when it succeeds, the
// centerline's noexcept queries. Must succeed or throw std::runtime_error / std::invalid_argument.
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "fuzz_support.hpp"
#include "supsafe/map_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static supsafe::fuzz::ScratchDir dir;
  const std::string path = dir.write("centerline.csv", data, size);
  try {
    const supsafe::Centerline c = supsafe::load_centerline_csv(path);
    const Eigen::Vector2d p0 = c.points().row(0);
    for (double f : {0.0, 0.25, 0.5, 0.999}) {
      const double s = f * c.length();
      const Eigen::Vector2d p = c.point_at(s) + Eigen::Vector2d(0.1, -0.2);
      (void)c.project(p);
      (void)c.project_local(p0, c.size() / 2, 3);
      (void)c.heading_at(s);
      (void)c.forward_distance(s, 0.5 * s);
    }
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  }
  return 0;
}
