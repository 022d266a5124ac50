#include "supsafe/centerline.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace supsafe {

namespace {

/// Segments shorter than this are rejected: their direction (and so the lateral sign) is noise.
constexpr double kMinSegment = 1e-9;  // [m]

double cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) noexcept {
  return a.x() * b.y() - a.y() * b.x();
}

/// Wrap s into [0, length), robust to s == length after rounding.
double wrap(double s, double length) noexcept {
  double r = std::fmod(s, length);
  if (r < 0.0) r += length;
  if (r >= length) r = 0.0;  // -tiny + length can round to length
  return r;
}

}  // namespace

Centerline::Centerline(const Eigen::MatrixX2d& points, const Eigen::MatrixX2d& half_widths)
    : points_(points), half_widths_(half_widths) {
  const Eigen::Index n = points_.rows();
  if (n < 3) {
    throw std::invalid_argument("supsafe: Centerline needs at least 3 points, got " + std::to_string(n));
  }
  if (!points_.allFinite()) throw std::invalid_argument("supsafe: Centerline points must be finite");
  if (half_widths_.rows() != 0) {
    if (half_widths_.rows() != n) {
      throw std::invalid_argument("supsafe: Centerline half_widths has " +
                                  std::to_string(half_widths_.rows()) + " rows, expected " +
                                  std::to_string(n) + " (one per point) or 0");
    }
    if (!half_widths_.allFinite() || (half_widths_.array() < 0.0).any()) {
      throw std::invalid_argument("supsafe: Centerline half_widths must be finite and >= 0");
    }
  }
  s_.resize(n);
  double acc = 0.0;
  for (Eigen::Index k = 0; k < n; ++k) {
    s_[k] = acc;
    const double len = (points_.row((k + 1) % n) - points_.row(k)).norm();
    if (!(len >= kMinSegment)) {
      throw std::invalid_argument("supsafe: Centerline segment " + std::to_string(k) + " (point " +
                                  std::to_string(k) + " to " + std::to_string((k + 1) % n) +
                                  ") has zero length: repeated point" +
                                  (k == n - 1 ? " (is the first point repeated at the end?)" : ""));
    }
    acc += len;
  }
  length_ = acc;
}

CenterlineProjection Centerline::project(const Eigen::Vector2d& p) const noexcept {
  return project_local(p, 0, size());
}

CenterlineProjection Centerline::project_local(const Eigen::Vector2d& p, int hint_segment,
                                               int window) const noexcept {
  const int n = size();
  window = std::max(window, 0);
  int first, count;
  if (2 * static_cast<long long>(window) + 1 >= n) {
    first = 0;  // the window covers the loop: a plain global search
    count = n;
  } else {
    const int hint = ((hint_segment % n) + n) % n;
    first = ((hint - window) % n + n) % n;
    count = 2 * window + 1;
  }

  double best_d2 = std::numeric_limits<double>::infinity();
  int best_k = first;
  double best_t = 0.0;
  for (int c = 0; c < count; ++c) {
    int k = first + c;
    if (k >= n) k -= n;
    const Eigen::Vector2d a = points_.row(k);
    const Eigen::Vector2d d = Eigen::Vector2d(points_.row(k + 1 == n ? 0 : k + 1)) - a;
    const double t = std::clamp((p - a).dot(d) / d.squaredNorm(), 0.0, 1.0);
    const double d2 = (p - (a + t * d)).squaredNorm();
    if (d2 < best_d2) {
      best_d2 = d2;
      best_k = k;
      best_t = t;
    }
  }

  const int k = best_k;
  const int k_next = k + 1 == n ? 0 : k + 1;
  const Eigen::Vector2d a = points_.row(k);
  const Eigen::Vector2d d = Eigen::Vector2d(points_.row(k_next)) - a;
  const double seg_len = d.norm();
  const Eigen::Vector2d foot = a + best_t * d;

  // Sign of the offset: against the segment's direction inside it; at a vertex (clamped t) the
  // segment direction is ambiguous for points beyond the corner, so use the bisecting tangent.
  Eigen::Vector2d tangent = d / seg_len;
  if (best_t <= 0.0 || best_t >= 1.0) {
    const int other = best_t <= 0.0 ? (k == 0 ? n - 1 : k - 1) : k_next;
    const int other_next = other + 1 == n ? 0 : other + 1;
    const Eigen::Vector2d od = Eigen::Vector2d(points_.row(other_next)) - Eigen::Vector2d(points_.row(other));
    const Eigen::Vector2d bis = tangent + od / od.norm();
    if (bis.squaredNorm() > 1e-12) tangent = bis;
  }
  const double dist = std::sqrt(best_d2);
  CenterlineProjection out;
  out.segment = k;
  out.s = wrap(s_[k] + best_t * seg_len, length_);
  out.lateral = cross(tangent, p - foot) < 0.0 ? -dist : dist;
  return out;
}

Eigen::Vector2d Centerline::point_at(double s) const noexcept {
  const int n = size();
  if (!std::isfinite(s)) return Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
  s = wrap(s, length_);
  // Last point with s_[k] <= s.
  int k = static_cast<int>(std::upper_bound(s_.data(), s_.data() + n, s) - s_.data()) - 1;
  k = std::clamp(k, 0, n - 1);
  const Eigen::Vector2d a = points_.row(k);
  const Eigen::Vector2d d = Eigen::Vector2d(points_.row(k + 1 == n ? 0 : k + 1)) - a;
  const double t = std::clamp((s - s_[k]) / d.norm(), 0.0, 1.0);
  return a + t * d;
}

double Centerline::heading_at(double s) const noexcept {
  const int n = size();
  if (!std::isfinite(s)) return std::numeric_limits<double>::quiet_NaN();
  s = wrap(s, length_);
  int k = static_cast<int>(std::upper_bound(s_.data(), s_.data() + n, s) - s_.data()) - 1;
  k = std::clamp(k, 0, n - 1);
  const Eigen::Vector2d d = Eigen::Vector2d(points_.row(k + 1 == n ? 0 : k + 1)) - Eigen::Vector2d(points_.row(k));
  return std::atan2(d.y(), d.x());
}

double Centerline::forward_distance(double s0, double s1) const noexcept {
  return wrap(s1 - s0, length_);
}

}  // namespace supsafe
