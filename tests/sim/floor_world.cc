#include "tests/sim/floor_world.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

namespace lessmap::sim {
namespace {

using Eigen::Vector2d;

constexpr double kMinRegionM2 = 0.01;
constexpr double kSimplifyM = 0.015;
constexpr double kGridM = 0.2;      // free-space analysis cell
constexpr double kSpurM = 4.0;
constexpr double kMinBlockM2 = 30.0;  // smaller closed paint blobs are not slot rows
constexpr int kMaxSplitDepth = 10;

// Offsets a closed pixel-space polygon outward by `d` pixels (mitred, capped at 2d).
std::vector<cv::Point2d> Offset(const std::vector<cv::Point>& poly, double d) {
  const size_t n = poly.size();
  double area = 0;
  for (size_t i = 0; i < n; ++i) {
    const cv::Point &p = poly[i], &q = poly[(i + 1) % n];
    area += static_cast<double>(p.x) * q.y - static_cast<double>(q.x) * p.y;
  }
  // In image coordinates (y down) a positive shoelace sum is clockwise on screen; the
  // outward normal of edge (dx, dy) is then (dy, -dx) for area > 0.
  const double s = area > 0 ? 1.0 : -1.0;
  std::vector<cv::Point2d> out;
  for (size_t i = 0; i < n; ++i) {
    const cv::Point2d a = poly[(i + n - 1) % n], b = poly[i], c = poly[(i + 1) % n];
    cv::Point2d e1 = b - a, e2 = c - b;
    e1 /= std::max(1e-9, std::hypot(e1.x, e1.y));
    e2 /= std::max(1e-9, std::hypot(e2.x, e2.y));
    const cv::Point2d n1(s * e1.y, -s * e1.x), n2(s * e2.y, -s * e2.x);
    cv::Point2d m = n1 + n2;
    const double len = std::hypot(m.x, m.y);
    if (len < 1e-9) {
      out.push_back(b + d * n1);
      continue;
    }
    m /= len;
    const double cos_half = std::max(0.5, m.x * n1.x + m.y * n1.y);
    out.push_back(b + (d / cos_half) * m);
  }
  return out;
}

// Simple polygons (pixel coordinates) of the regions of `mask`; regions with holes are cut
// at a hole's centre column into pieces without holes.
void Vectorize(const cv::Mat& mask, const cv::Point& origin, double eps_px, double min_px,
               int depth, std::vector<std::vector<cv::Point2d>>* out) {
  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Vec4i> hier;
  cv::findContours(mask.clone(), contours, hier, cv::RETR_CCOMP, cv::CHAIN_APPROX_NONE);
  for (size_t i = 0; i < contours.size(); ++i) {
    if (hier[i][3] != -1) continue;  // a hole; handled with its parent
    const double area = cv::contourArea(contours[i]);
    if (area + cv::arcLength(contours[i], true) / 2 < min_px) continue;
    if (hier[i][2] != -1 && depth < kMaxSplitDepth) {
      cv::Mat region = cv::Mat::zeros(mask.size(), CV_8U);
      cv::drawContours(region, contours, static_cast<int>(i), cv::Scalar(255), cv::FILLED,
                       cv::LINE_8, hier, 1);
      region &= mask;
      const cv::Moments mo = cv::moments(contours[hier[i][2]]);
      const int cx = mo.m00 > 0 ? static_cast<int>(mo.m10 / mo.m00)
                                : contours[hier[i][2]][0].x;
      const cv::Rect bb = cv::boundingRect(contours[i]);
      const int cut = std::clamp(cx, bb.x + 1, bb.x + bb.width - 1);
      const cv::Rect left(bb.x, bb.y, cut - bb.x, bb.height);
      const cv::Rect right(cut, bb.y, bb.x + bb.width - cut, bb.height);
      for (const cv::Rect& r : {left, right}) {
        if (r.width <= 0) continue;
        Vectorize(region(r), origin + r.tl(), eps_px, min_px, depth + 1, out);
      }
      continue;
    }
    std::vector<cv::Point> approx;
    cv::approxPolyDP(contours[i], approx, eps_px, true);
    if (approx.size() < 3) continue;
    std::vector<cv::Point2d> poly = Offset(approx, 0.5);  // pixel centres -> pixel edges
    for (auto& p : poly) p += cv::Point2d(origin);
    out->push_back(std::move(poly));
  }
}

MarkingType Classify(const std::vector<Vector2d>& poly) {
  std::vector<cv::Point2f> pts;
  for (const auto& p : poly) pts.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
  const cv::RotatedRect r = cv::minAreaRect(pts);
  const double lo = std::min(r.size.width, r.size.height);
  const double hi = std::max(r.size.width, r.size.height);
  if (lo <= 0) return MarkingType::kSymbol;
  const double fill = std::abs(SignedArea(poly)) / (lo * hi);
  if (fill < 0.85) return MarkingType::kSymbol;
  if (lo <= 0.3 && hi / lo > 5) {
    if (hi >= 6.0) return MarkingType::kLaneSolid;
    if (hi >= 3.5) return MarkingType::kSlotLine;
    return MarkingType::kLaneDashed;
  }
  if (lo <= 0.7 && hi >= 2.0) return MarkingType::kStopLine;
  return MarkingType::kSymbol;
}

// Zhang-Suen thinning of a 0/1 image in place.
void Thin(cv::Mat& img) {
  cv::Mat marker;
  bool changed = true;
  while (changed) {
    changed = false;
    for (int pass = 0; pass < 2; ++pass) {
      marker = cv::Mat::zeros(img.size(), CV_8U);
      for (int r = 1; r + 1 < img.rows; ++r)
        for (int c = 1; c + 1 < img.cols; ++c) {
          if (!img.at<uint8_t>(r, c)) continue;
          const int p2 = img.at<uint8_t>(r - 1, c), p3 = img.at<uint8_t>(r - 1, c + 1);
          const int p4 = img.at<uint8_t>(r, c + 1), p5 = img.at<uint8_t>(r + 1, c + 1);
          const int p6 = img.at<uint8_t>(r + 1, c), p7 = img.at<uint8_t>(r + 1, c - 1);
          const int p8 = img.at<uint8_t>(r, c - 1), p9 = img.at<uint8_t>(r - 1, c - 1);
          const int b = p2 + p3 + p4 + p5 + p6 + p7 + p8 + p9;
          const int a = (!p2 && p3) + (!p3 && p4) + (!p4 && p5) + (!p5 && p6) + (!p6 && p7) +
                        (!p7 && p8) + (!p8 && p9) + (!p9 && p2);
          const bool m1 = pass == 0 ? (p2 * p4 * p6 == 0) : (p2 * p4 * p8 == 0);
          const bool m2 = pass == 0 ? (p4 * p6 * p8 == 0) : (p2 * p6 * p8 == 0);
          if (a == 1 && b >= 2 && b <= 6 && m1 && m2) marker.at<uint8_t>(r, c) = 1;
        }
      if (cv::countNonZero(marker)) changed = true;
      img.setTo(0, marker);
    }
  }
}

}  // namespace

std::vector<std::vector<Vector2d>> AislesFromFreeSpace(const cv::Mat& paint, double mpp,
                                                       double clearance_m) {
  std::vector<std::vector<Vector2d>> out;
  if (paint.empty()) return out;
  // Coarse grid: a cell is blocked if any paint falls in it.
  const double cell_px = kGridM / mpp;
  const cv::Size grid(std::max(1, static_cast<int>(std::ceil(paint.cols / cell_px))),
                      std::max(1, static_cast<int>(std::ceil(paint.rows / cell_px))));
  cv::Mat frac;
  cv::Mat paint01 = paint != 0;
  cv::resize(paint01, frac, grid, 0, 0, cv::INTER_AREA);
  // Paint does not block a car, but slot rows are not aisles. Closing bridges the gaps
  // between parallel slot lines (< 2.6 m) so rows become solid blocks; opening then drops
  // thin in-aisle paint (lane lines, stop lines, arrows), and small blobs are dropped too.
  cv::Mat blocked = frac > 0;
  auto disk = [](double m) {
    const int k = std::max(3, 2 * static_cast<int>(m / (2 * kGridM)) + 1);  // odd, <= m
    return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k));
  };
  cv::morphologyEx(blocked, blocked, cv::MORPH_CLOSE, disk(2.7));
  cv::morphologyEx(blocked, blocked, cv::MORPH_OPEN, disk(1.5));
  {
    cv::Mat lab, stats, cent;
    const int n = cv::connectedComponentsWithStats(blocked, lab, stats, cent, 8, CV_32S);
    const int min_cells = static_cast<int>(kMinBlockM2 / (kGridM * kGridM));
    for (int i = 1; i < n; ++i)
      if (stats.at<int>(i, cv::CC_STAT_AREA) < min_cells) blocked.setTo(0, lab == i);
  }
  cv::Mat free = blocked == 0;
  // Border is blocked: the ground ends there.
  cv::rectangle(free, cv::Rect(0, 0, free.cols, free.rows), cv::Scalar(0), 1);
  cv::Mat dist;
  cv::distanceTransform(free, dist, cv::DIST_L2, 5);
  cv::Mat band = (dist * kGridM >= clearance_m) / 255;
  if (cv::countNonZero(band) == 0) return out;
  Thin(band);
  // Trace the skeleton graph: nodes are pixels with 1 or >= 3 neighbours.
  auto at = [&](int r, int c) {
    return r >= 0 && c >= 0 && r < band.rows && c < band.cols && band.at<uint8_t>(r, c);
  };
  auto neighbours = [&](int r, int c) {
    std::vector<cv::Point> nb;
    for (int dr = -1; dr <= 1; ++dr)
      for (int dc = -1; dc <= 1; ++dc)
        if ((dr || dc) && at(r + dr, c + dc)) nb.emplace_back(c + dc, r + dr);
    return nb;
  };
  // Node pixels (ends and junctions) grouped into clusters: a junction is often a few
  // adjacent pixels, and its branches must meet at one node.
  cv::Mat node_mask = cv::Mat::zeros(band.size(), CV_8U);
  for (int r = 0; r < band.rows; ++r)
    for (int c = 0; c < band.cols; ++c)
      if (band.at<uint8_t>(r, c)) {
        const size_t n = neighbours(r, c).size();
        if (n == 1 || n >= 3) node_mask.at<uint8_t>(r, c) = 1;
      }
  cv::Mat cluster;
  cv::connectedComponents(node_mask, cluster, 8, CV_32S);
  cv::Mat visited = cv::Mat::zeros(band.size(), CV_8U);  // edge pixels already traced
  struct Path {
    std::vector<cv::Point> pts;
    int a, b;  // end clusters (-1: none, a closed loop half)
  };
  std::vector<Path> paths;
  auto walk = [&](cv::Point prev, cv::Point cur, std::vector<cv::Point>* pts) {
    while (true) {
      pts->push_back(cur);
      if (node_mask.at<uint8_t>(cur.y, cur.x)) return true;
      visited.at<uint8_t>(cur.y, cur.x) = 1;
      cv::Point next(-1, -1);
      for (const cv::Point& q : neighbours(cur.y, cur.x)) {
        if (q == prev || (q == (*pts)[0] && pts->size() < 3)) continue;
        if (node_mask.at<uint8_t>(q.y, q.x) || !visited.at<uint8_t>(q.y, q.x)) {
          next = q;
          break;
        }
      }
      if (next.x < 0) return false;
      prev = cur;
      cur = next;
    }
  };
  for (int r = 0; r < band.rows; ++r)
    for (int c = 0; c < band.cols; ++c) {
      if (!node_mask.at<uint8_t>(r, c)) continue;
      for (const cv::Point& start : neighbours(r, c)) {
        if (node_mask.at<uint8_t>(start.y, start.x) || visited.at<uint8_t>(start.y, start.x))
          continue;
        Path p;
        p.pts = {{c, r}};
        walk(cv::Point(c, r), start, &p.pts);
        p.a = cluster.at<int>(r, c);
        const cv::Point e = p.pts.back();
        p.b = node_mask.at<uint8_t>(e.y, e.x) ? cluster.at<int>(e.y, e.x) : -1;
        paths.push_back(std::move(p));
      }
    }
  // Skeleton loops without any junction (a ring road): split each into two halves so the
  // route graph sees a cycle between two nodes.
  for (int r = 0; r < band.rows; ++r)
    for (int c = 0; c < band.cols; ++c) {
      if (!band.at<uint8_t>(r, c) || visited.at<uint8_t>(r, c) || node_mask.at<uint8_t>(r, c))
        continue;
      std::vector<cv::Point> loop = {{c, r}};
      visited.at<uint8_t>(r, c) = 1;
      cv::Point cur(c, r);
      while (true) {
        cv::Point next(-1, -1);
        for (const cv::Point& q : neighbours(cur.y, cur.x))
          if (!visited.at<uint8_t>(q.y, q.x)) {
            next = q;
            break;
          }
        if (next.x < 0) break;
        visited.at<uint8_t>(next.y, next.x) = 1;
        loop.push_back(next);
        cur = next;
      }
      if (loop.size() < 8) continue;
      loop.push_back(loop.front());
      const size_t mid = loop.size() / 2;
      paths.push_back({std::vector<cv::Point>(loop.begin(), loop.begin() + mid + 1), -1, -1});
      paths.push_back({std::vector<cv::Point>(loop.begin() + mid, loop.end()), -1, -1});
    }
  // Prune short spurs (paths with a free end), a few rounds.
  for (int round = 0; round < 3; ++round) {
    std::map<int, int> degree;
    for (const auto& p : paths) {
      if (p.a >= 0) ++degree[p.a];
      if (p.b >= 0) ++degree[p.b];
    }
    std::vector<Path> kept;
    for (const auto& p : paths) {
      const double len = cv::arcLength(p.pts, false) * kGridM;
      const bool spur = (p.a >= 0 && degree[p.a] == 1) || (p.b >= 0 && degree[p.b] == 1);
      if (spur && len < kSpurM) continue;
      kept.push_back(p);
    }
    paths.swap(kept);
  }
  const double rows_m = paint.rows * mpp;
  for (const auto& p : paths) {
    std::vector<cv::Point> simple;
    cv::approxPolyDP(p.pts, simple, 0.3 / kGridM, false);
    std::vector<Vector2d> line;
    for (const auto& q : simple)
      line.emplace_back((q.x + 0.5) * kGridM, rows_m - (q.y + 0.5) * kGridM);
    if (cv::arcLength(p.pts, false) * kGridM >= 1.0) out.push_back(std::move(line));
  }
  return out;
}

absl::StatusOr<World> WorldFromFloorMat(const cv::Mat& bgr, double mpp, uint64_t seed,
                                        const std::string& name) {
  if (!(mpp > 0.0) || !std::isfinite(mpp))
    return absl::InvalidArgumentError(
        absl::StrCat("metres per pixel must be positive, got ", mpp));
  if (bgr.empty() || bgr.type() != CV_8UC3)
    return absl::InvalidArgumentError("floor image must be a non-empty 8-bit BGR image");
  if (static_cast<double>(bgr.total()) > 400e6)
    return absl::InvalidArgumentError("floor image is over 400 Mpx");
  cv::Mat hsv;
  cv::cvtColor(bgr, hsv, cv::COLOR_BGR2HSV);
  cv::Mat white, yellow;
  cv::inRange(hsv, cv::Scalar(0, 0, 170), cv::Scalar(180, 60, 255), white);
  cv::inRange(hsv, cv::Scalar(15, 80, 100), cv::Scalar(40, 255, 255), yellow);
  white &= ~yellow;

  World w;
  w.name = name;
  w.raster_mpp = mpp;
  w.bounds = Eigen::AlignedBox2d(Vector2d(0, 0), Vector2d(bgr.cols * mpp, bgr.rows * mpp));
  const double eps_px = std::max(0.5, kSimplifyM / mpp);
  const double min_px = kMinRegionM2 / (mpp * mpp);
  int32_t id = 1;
  for (const auto& [mask, colour] :
       {std::pair<cv::Mat, Label>(white, Label::kWhitePaint), {yellow, Label::kYellowPaint}}) {
    std::vector<std::vector<cv::Point2d>> polys;
    Vectorize(mask, cv::Point(0, 0), eps_px, min_px, 0, &polys);
    for (const auto& poly : polys) {
      Marking m;
      m.id = id++;
      m.colour = colour;
      // Pixel-edge coordinates (u, v) -> W: x = (u + 0.5) mpp, y = (rows - v - 0.5) mpp.
      for (const auto& p : poly)
        m.polygon.emplace_back((p.x + 0.5) * mpp, (bgr.rows - p.y - 0.5) * mpp);
      MakeCounterClockwise(&m.polygon);
      m.type = Classify(m.polygon);
      w.markings.push_back(std::move(m));
    }
  }
  w.aisles = AislesFromFreeSpace(white | yellow, mpp);
  RETURN_IF_ERROR(RasterizeWorld(&w, seed));
  return w;
}

absl::StatusOr<World> WorldFromFloorImage(const std::string& png_path, double mpp,
                                          uint64_t seed) {
  if (!(mpp > 0.0) || !std::isfinite(mpp))
    return absl::InvalidArgumentError(
        absl::StrCat("metres per pixel must be positive, got ", mpp));
  std::error_code ec;
  if (!std::filesystem::is_regular_file(png_path, ec))
    return absl::NotFoundError(absl::StrCat("floor image '", png_path, "' not found"));
  const cv::Mat img = cv::imread(png_path, cv::IMREAD_COLOR);
  if (img.empty())
    return absl::InvalidArgumentError(
        absl::StrCat("floor image '", png_path, "' could not be decoded as an image"));
  return WorldFromFloorMat(img, mpp, seed,
                           "floor:" + std::filesystem::path(png_path).filename().string());
}

}  // namespace lessmap::sim
