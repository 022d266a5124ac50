#include "supsafe/pure_pursuit.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace supsafe {

void PurePursuitParams::validate() const {
  auto require = [](bool ok, const char* field) {
    if (!ok) throw std::invalid_argument(std::string("supsafe: PurePursuitParams.") + field + " is out of range");
  };
  require(std::isfinite(lookahead) && lookahead > 0.0, "lookahead");
  require(std::isfinite(wheelbase) && wheelbase > 0.0, "wheelbase");
  require(std::isfinite(max_steer) && max_steer > 0.0 && max_steer < 1.5707963267948966, "max_steer");
  require(search_window >= 1, "search_window");
}

PurePursuit::PurePursuit(Centerline centerline, const PurePursuitParams& params)
    : centerline_(std::move(centerline)), params_(params) {
  params_.validate();
}

double PurePursuit::steer(double x, double y, double yaw) const noexcept {
  if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(yaw)) return 0.0;
  const Eigen::Vector2d p(x, y);
  CenterlineProjection foot;
  if (hint_segment_ >= 0) {
    foot = centerline_.project_local(p, hint_segment_, params_.search_window);
    // A jump (teleport, reset) can leave the local window; a far foot point means: search all.
    if (std::abs(foot.lateral) > params_.lookahead) foot = centerline_.project(p);
  } else {
    foot = centerline_.project(p);
  }
  hint_segment_ = foot.segment;

  const Eigen::Vector2d target = centerline_.point_at(foot.s + params_.lookahead);
  const Eigen::Vector2d d = target - p;
  const double distance = d.norm();
  if (distance < 1e-9) return 0.0;
  const double alpha = std::atan2(d.y(), d.x()) - yaw;
  const double delta = std::atan(2.0 * params_.wheelbase * std::sin(alpha) / distance);
  return std::clamp(delta, -params_.max_steer, params_.max_steer);
}

}  // namespace supsafe
