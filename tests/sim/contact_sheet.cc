#include "tests/sim/contact_sheet.h"

#include <algorithm>
#include <cmath>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "common/geometry/features.h"

namespace lessmap::sim {
namespace {

constexpr int kTileW = 480, kTileH = 360;  // one camera image in the sheet
constexpr int kMapH = 2 * kTileH;          // top view height (north up)

void Caption(cv::Mat* img, const std::string& text, cv::Point at, double scale = 0.6) {
  cv::putText(*img, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(0, 0, 0), 3, cv::LINE_AA);
  cv::putText(*img, text, at, cv::FONT_HERSHEY_SIMPLEX, scale, cv::Scalar(255, 255, 255), 1,
              cv::LINE_AA);
}

}  // namespace

cv::Vec3b LabelColour(uint8_t label) {
  switch (static_cast<Label>(label)) {
    case Label::kGround: return {70, 70, 70};
    case Label::kWhitePaint: return {255, 255, 255};
    case Label::kYellowPaint: return {0, 215, 255};
    case Label::kOther: return {40, 40, 200};
    default: return {0, 0, 0};
  }
}

absl::StatusOr<cv::Mat> MakeContactSheet(const World& world, const ContactSheetInput& in) {
  if (in.images.empty()) return absl::InvalidArgumentError("contact sheet: no camera images");
  for (const cv::Mat& im : in.images)
    if (im.empty() || im.type() != CV_8UC3 || im.size() != in.images[0].size())
      return absl::InvalidArgumentError("contact sheet: images must be non-empty BGR of one size");
  if (!in.labels.empty() && in.labels.size() != in.images.size())
    return absl::InvalidArgumentError(absl::StrCat("contact sheet: ", in.labels.size(),
                                                   " label masks for ", in.images.size(),
                                                   " images"));
  if (!in.names.empty() && in.names.size() != in.images.size())
    return absl::InvalidArgumentError("contact sheet: camera names do not match the images");

  // Camera tiles: two columns; label masks (if any) as smaller tiles below.
  const int ncam = static_cast<int>(in.images.size());
  const int grid_rows = (ncam + 1) / 2;
  const bool with_labels = !in.labels.empty();
  const int label_h = kTileH / 2, label_w = kTileW / 2;
  const int label_rows = with_labels ? (ncam + 3) / 4 : 0;
  const int left_w = 2 * kTileW;
  const int left_h = grid_rows * kTileH + label_rows * label_h;

  // Top view: albedo scaled to kMapH rows (or the left column's height), north up.
  const int map_h = std::max(kMapH, left_h);
  cv::Mat top;
  double px_per_m = 1.0;
  Eigen::Vector2d origin = world.raster_origin;
  double world_h_m = 1.0;
  if (!world.albedo.empty()) {
    px_per_m = map_h / (world.albedo.rows * world.raster_mpp);
    world_h_m = world.albedo.rows * world.raster_mpp;
    cv::Mat scaled;
    cv::resize(world.albedo, scaled,
               cv::Size(std::max(1, int(std::lround(world.albedo.cols * world.raster_mpp * px_per_m))),
                        map_h),
               0, 0, cv::INTER_AREA);
    cv::flip(scaled, top, 0);
  } else {
    const Eigen::AlignedBox2d b = world.bounds.isEmpty()
                                      ? Eigen::AlignedBox2d(Eigen::Vector2d(0, 0), Eigen::Vector2d(10, 10))
                                      : world.bounds;
    origin = b.min();
    world_h_m = b.sizes().y();
    px_per_m = map_h / world_h_m;
    top = cv::Mat(map_h, int(b.sizes().x() * px_per_m), CV_8UC3, cv::Scalar(90, 90, 90));
  }
  auto to_px = [&](const Eigen::Vector2d& p) {
    return cv::Point2f(float((p.x() - origin.x()) * px_per_m),
                       float((world_h_m - (p.y() - origin.y())) * px_per_m));
  };
  for (const Occluder& o : world.occluders) {
    const Eigen::Rotation2Dd r(o.yaw);
    std::vector<cv::Point> pts;
    for (auto [sx, sy] : {std::pair{1, 1}, {-1, 1}, {-1, -1}, {1, -1}}) {
      const cv::Point2f q = to_px(o.center + r * Eigen::Vector2d(sx * o.half_extent.x(), sy * o.half_extent.y()));
      pts.emplace_back(int(std::lround(q.x)), int(std::lround(q.y)));
    }
    cv::fillConvexPoly(top, pts, cv::Scalar(o.colour_bgr[0], o.colour_bgr[1], o.colour_bgr[2]), cv::LINE_AA);
    cv::polylines(top, pts, true, cv::Scalar(20, 20, 20), 1, cv::LINE_AA);
  }
  if (in.route.size() >= 2) {
    std::vector<cv::Point> line;
    for (const auto& p : in.route) {
      const cv::Point2f q = to_px(p);
      line.emplace_back(int(std::lround(q.x)), int(std::lround(q.y)));
    }
    cv::polylines(top, line, false, cv::Scalar(255, 200, 0), 2, cv::LINE_AA);
  }
  {
    // The vehicle: its outline (rear overhang 1 m, front 0.9 m past the front axle) and a
    // heading tick.
    const double half_w = 0.95, rear = -1.0, front = in.wheelbase_m + 0.9;
    std::vector<cv::Point> pts;
    for (const Eigen::Vector2d& c : {Eigen::Vector2d(front, half_w), Eigen::Vector2d(rear, half_w),
                                     Eigen::Vector2d(rear, -half_w), Eigen::Vector2d(front, -half_w)}) {
      const cv::Point2f q = to_px(in.world_from_body * c);
      pts.emplace_back(int(std::lround(q.x)), int(std::lround(q.y)));
    }
    cv::fillConvexPoly(top, pts, cv::Scalar(0, 0, 255), cv::LINE_AA);
    const cv::Point2f a = to_px(in.world_from_body * Eigen::Vector2d(0.0, 0.0));
    const cv::Point2f b = to_px(in.world_from_body * Eigen::Vector2d(front + 3.0, 0.0));
    cv::arrowedLine(top, a, b, cv::Scalar(0, 255, 255), 2, cv::LINE_AA, 0, 0.3);
  }

  cv::Mat sheet(std::max(left_h, map_h) + 30, left_w + top.cols, CV_8UC3, cv::Scalar(30, 30, 30));
  for (int k = 0; k < ncam; ++k) {
    cv::Mat tile;
    cv::resize(in.images[k], tile, cv::Size(kTileW, kTileH), 0, 0, cv::INTER_AREA);
    const cv::Rect roi((k % 2) * kTileW, (k / 2) * kTileH, kTileW, kTileH);
    tile.copyTo(sheet(roi));
    if (!in.names.empty()) Caption(&sheet, in.names[k], roi.tl() + cv::Point(8, 24));
    if (with_labels) {
      cv::Mat colour(in.labels[k].size(), CV_8UC3);
      for (int r = 0; r < colour.rows; ++r)
        for (int c = 0; c < colour.cols; ++c)
          colour.at<cv::Vec3b>(r, c) = LabelColour(in.labels[k].at<uchar>(r, c));
      cv::resize(colour, tile, cv::Size(label_w, label_h), 0, 0, cv::INTER_NEAREST);
      const cv::Rect lroi((k % 4) * label_w, grid_rows * kTileH + (k / 4) * label_h, label_w, label_h);
      tile.copyTo(sheet(lroi));
      if (!in.names.empty()) Caption(&sheet, in.names[k] + " labels", lroi.tl() + cv::Point(6, 18), 0.45);
    }
  }
  top.copyTo(sheet(cv::Rect(left_w, 0, top.cols, top.rows)));
  Caption(&sheet, in.caption.empty() ? world.name : in.caption,
          cv::Point(8, sheet.rows - 9), 0.55);
  return sheet;
}

absl::Status WriteContactSheet(const std::string& png_path, const World& world,
                               const ContactSheetInput& in) {
  auto sheet = MakeContactSheet(world, in);
  if (!sheet.ok()) return sheet.status();
  bool ok = false;
  try {
    ok = cv::imwrite(png_path, *sheet, {cv::IMWRITE_PNG_COMPRESSION, 3});
  } catch (const cv::Exception& e) {
    return absl::PermissionDeniedError(absl::StrCat("cannot write contact sheet ", png_path, ": ", e.what()));
  }
  if (!ok) return absl::PermissionDeniedError(absl::StrCat("cannot write contact sheet ", png_path));
  return absl::OkStatus();
}

}  // namespace lessmap::sim
