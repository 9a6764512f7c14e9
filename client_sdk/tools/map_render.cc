#include "client_sdk/tools/map_render.h"

#include <algorithm>

#include <opencv2/imgproc.hpp>

#include "common/fusion/log_odds.h"

namespace lessmap::tools {

cv::Mat RenderMap(const MapRenderInput& in) {
  Eigen::AlignedBox2d box;
  for (const auto& l : in.lines) {
    box.extend(l.p0);
    box.extend(l.p1);
  }
  for (const auto& r : in.routes)
    for (const auto& p : r) box.extend(p);
  if (box.isEmpty()) box.extend(Eigen::Vector2d(0, 0)).extend(Eigen::Vector2d(10, 10));
  const double margin = 3.0;
  const Eigen::Vector2d lo = box.min() - Eigen::Vector2d(margin, margin);
  const Eigen::Vector2d size = box.sizes() + 2.0 * Eigen::Vector2d(margin, margin);
  const double s = std::min(in.pixels_per_metre, 4000.0 / std::max(size.x(), size.y()));
  const int w = std::max(64, static_cast<int>(size.x() * s));
  const int h = std::max(64, static_cast<int>(size.y() * s)) + 30;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(30, 30, 30));
  auto px = [&](const Eigen::Vector2d& p) {
    return cv::Point(static_cast<int>((p.x() - lo.x()) * s), h - 1 - static_cast<int>((p.y() - lo.y()) * s));
  };
  for (const auto& l : in.lines) {
    const double c = ProbabilityFromLogOdds(l.log_odds);
    const double t = std::clamp((c - 0.5) / 0.5, 0.0, 1.0);
    const cv::Scalar col(40, 60 + 195 * t, 255 * (1.0 - t) + 40 * t);
    cv::line(img, px(l.p0), px(l.p1), col, 1, cv::LINE_AA);
  }
  for (size_t r = 0; r < in.routes.size(); ++r) {
    const cv::Scalar col = r < in.route_colours.size() ? in.route_colours[r] : cv::Scalar(255, 200, 0);
    for (size_t i = 1; i < in.routes[r].size(); ++i)
      cv::line(img, px(in.routes[r][i - 1]), px(in.routes[r][i]), col, 1, cv::LINE_AA);
  }
  for (const auto& [a, b] : in.loop_links) cv::line(img, px(a), px(b), cv::Scalar(255, 0, 255), 1);
  cv::putText(img, in.title, cv::Point(8, 20), cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(230, 230, 230), 1,
              cv::LINE_AA);
  return img;
}

}  // namespace lessmap::tools
