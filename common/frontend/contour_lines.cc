#include "common/frontend/contour_lines.h"

#include <algorithm>
#include <cmath>

#include <Eigen/Eigenvalues>
#include <opencv2/imgproc.hpp>

namespace lessmap {
namespace {

struct RawPoint {
  Eigen::Vector2d position;  // B, metres (cell centre)
  Eigen::Vector2d normal;
  float confidence = 0.f;
  bool artificial = false;
};

double Cross(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return a.x() * b.y() - a.y() * b.x();
}

// PCA line through points[idx[begin..end)].
LineFeature FitLine(const std::vector<RawPoint>& pts, const std::vector<int>& idx, int begin,
                    int end) {
  const int n = end - begin;
  Eigen::Vector2d c = Eigen::Vector2d::Zero(), nsum = Eigen::Vector2d::Zero();
  double conf = 0.0;
  for (int i = begin; i < end; ++i) {
    c += pts[idx[i]].position;
    nsum += pts[idx[i]].normal;
    conf += pts[idx[i]].confidence;
  }
  c /= n;
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (int i = begin; i < end; ++i) {
    const Eigen::Vector2d d = pts[idx[i]].position - c;
    cov += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  const Eigen::Vector2d dir = es.eigenvectors().col(1);
  Eigen::Vector2d normal(-dir.y(), dir.x());
  if (normal.dot(nsum) < 0.0) normal = -normal;
  double lo = 1e18, hi = -1e18, sq = 0.0;
  for (int i = begin; i < end; ++i) {
    const Eigen::Vector2d d = pts[idx[i]].position - c;
    const double s = d.dot(dir);
    lo = std::min(lo, s);
    hi = std::max(hi, s);
    sq += std::pow(d.dot(normal), 2);
  }
  LineFeature line;
  line.p0 = c + lo * dir;
  line.p1 = c + hi * dir;
  line.normal = normal;
  line.confidence = static_cast<float>(conf / n);
  line.point_count = n;
  line.fit_rms = static_cast<float>(std::sqrt(sq / n));
  return line;
}

}  // namespace

FrameFeatures ContourLineExtractor::Extract(const cv::Mat& label, const cv::Mat& confidence,
                                            const BevGrid& grid) {
  FrameFeatures out;
  const double cell = grid.cell_m();
  // Paint mask and the mask of cells that make a contour point artificial.
  paint_.create(label.size(), CV_8U);
  bad_.create(label.size(), CV_8U);
  for (int r = 0; r < label.rows; ++r) {
    const uint8_t* l = label.ptr<uint8_t>(r);
    uint8_t* p = paint_.ptr<uint8_t>(r);
    uint8_t* b = bad_.ptr<uint8_t>(r);
    for (int c = 0; c < label.cols; ++c) {
      const Label v = static_cast<Label>(l[c]);
      p[c] = IsMarking(v) ? 255 : 0;
      b[c] = (v == Label::kInvalid || v == Label::kOther) ? 255 : 0;
    }
  }
  if (o_.artificial_radius_cells > 0) {
    const int k = 2 * o_.artificial_radius_cells + 1;
    cv::dilate(bad_, bad_, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k)));
  }
  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Vec4i> hierarchy;
  cv::findContours(paint_, contours, hierarchy, cv::RETR_CCOMP, cv::CHAIN_APPROX_NONE);

  const double min_area_cells = o_.min_contour_area_m2 / (cell * cell);
  const int hw = std::max(1, o_.tangent_half_window);
  const double cos_dev = std::cos(o_.max_normal_deviation_rad);
  std::vector<RawPoint> pts;
  std::vector<int> idx;
  int contour_id = 0;
  for (size_t ci = 0; ci < contours.size(); ++ci) {
    const auto& cont = contours[ci];
    const int n = static_cast<int>(cont.size());
    if (n < 2 * hw + 2) continue;
    if (std::abs(cv::contourArea(cont)) < min_area_cells) continue;
    const bool hole = hierarchy[ci][3] >= 0;

    // Confidence and positions in B.
    int white = 0, yellow = 0;
    double conf_sum = 0.0;
    pts.resize(n);
    double area2 = 0.0;
    for (int i = 0; i < n; ++i) {
      const cv::Point& q = cont[i];
      pts[i].position = grid.CellToBody(q.x, q.y);
      pts[i].confidence = confidence.at<float>(q);
      pts[i].artificial = bad_.at<uint8_t>(q) != 0;
      conf_sum += pts[i].confidence;
    }
    for (int i = 0; i < n; ++i) area2 += Cross(pts[i].position, pts[(i + 1) % n].position);
    if (conf_sum / n < o_.min_contour_confidence) continue;
    // Outward = to the right of travel on a counter-clockwise outer contour; a hole's points
    // are paint cells around the hole, so its outward side is the hole's inside.
    const bool right_is_out = (area2 > 0.0) != hole;
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d t =
          (pts[(i + hw) % n].position - pts[(i - hw + n) % n].position).normalized();
      pts[i].normal = right_is_out ? Eigen::Vector2d(t.y(), -t.x()) : Eigen::Vector2d(-t.y(), t.x());
    }
    // Class by majority, voted by the cells 1.5 cells inside the edge: edge cells mix paint
    // and ground colour.
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector2d inside =
          Eigen::Vector2d(cont[i].x, cont[i].y) - 1.5 * BevGrid::BodyDirToCell(pts[i].normal);
      const int col = std::clamp(static_cast<int>(std::lround(inside.x())), 0, label.cols - 1);
      const int row = std::clamp(static_cast<int>(std::lround(inside.y())), 0, label.rows - 1);
      const Label v = static_cast<Label>(label.at<uint8_t>(row, col));
      white += v == Label::kWhitePaint;
      yellow += v == Label::kYellowPaint;
    }
    for (int i = 0; i < n; ++i) pts[i].position += 0.5 * cell * pts[i].normal;

    // Runs of non-artificial points in contour order. A closed contour without artificial
    // points starts at its sharpest turn so the wrap does not cut a straight edge.
    int start = -1;
    for (int i = 0; i < n; ++i)
      if (pts[i].artificial && !pts[(i + 1) % n].artificial) start = (i + 1) % n;
    const bool closed = start < 0;
    if (closed) {
      if (pts[0].artificial) continue;  // all artificial
      double worst = 2.0;
      for (int i = 0; i < n; ++i) {
        const double d = pts[i].normal.dot(pts[(i + n - 1) % n].normal);
        if (d < worst) worst = d, start = i;
      }
    }
    const Label cls = yellow > white ? Label::kYellowPaint : Label::kWhitePaint;
    std::vector<std::pair<int, int>> clusters;  // [begin, end) into idx
    idx.clear();
    for (int k = 0; k < n; ++k) {
      const int i = (start + k) % n;
      if (pts[i].artificial) {
        idx.push_back(-1);
      } else {
        idx.push_back(i);
      }
    }
    // Region growing over idx (-1 breaks a run).
    int b = 0;
    const int m = static_cast<int>(idx.size());
    while (b < m) {
      if (idx[b] < 0) {
        ++b;
        continue;
      }
      Eigen::Vector2d nsum = pts[idx[b]].normal;
      int e = b + 1;
      while (e < m && idx[e] >= 0 && pts[idx[e]].normal.dot(nsum.normalized()) >= cos_dev) {
        nsum += pts[idx[e]].normal;
        ++e;
      }
      clusters.emplace_back(b, e);
      b = e;
    }
    // Closed contour: the last cluster continues into the first when their normals agree.
    if (closed && clusters.size() >= 2) {
      auto& first = clusters.front();
      const auto& last = clusters.back();
      Eigen::Vector2d n1 = Eigen::Vector2d::Zero(), n2 = Eigen::Vector2d::Zero();
      for (int i = first.first; i < first.second; ++i) n1 += pts[idx[i]].normal;
      for (int i = last.first; i < last.second; ++i) n2 += pts[idx[i]].normal;
      if (n1.normalized().dot(n2.normalized()) >= cos_dev) {
        std::vector<int> merged(idx.begin() + last.first, idx.begin() + last.second);
        merged.insert(merged.end(), idx.begin() + first.first, idx.begin() + first.second);
        const int nb = static_cast<int>(idx.size());
        idx.insert(idx.end(), merged.begin(), merged.end());
        clusters.pop_back();
        clusters.front() = {nb, static_cast<int>(idx.size())};
      }
    }
    // Fit, splitting curved clusters at their worst point.
    std::vector<std::pair<int, int>> stack(clusters.rbegin(), clusters.rend());
    bool any = false;
    while (!stack.empty()) {
      const auto [cb, ce] = stack.back();
      stack.pop_back();
      if (ce - cb < o_.min_cluster_points) continue;
      LineFeature line = FitLine(pts, idx, cb, ce);
      if (line.fit_rms > o_.max_fit_rms_m && ce - cb >= 2 * o_.min_cluster_points) {
        int worst = cb;
        double wd = -1.0;
        for (int i = cb + o_.min_cluster_points / 2; i < ce - o_.min_cluster_points / 2; ++i) {
          const double d = std::abs(line.SignedDistance(pts[idx[i]].position));
          if (d > wd) wd = d, worst = i;
        }
        stack.emplace_back(worst, ce);
        stack.emplace_back(cb, worst);
        continue;
      }
      if (line.fit_rms > o_.max_fit_rms_m) continue;
      line.label = cls;
      line.contour_id = contour_id;
      const int line_id = static_cast<int>(out.lines.size());
      out.lines.push_back(line);
      any = true;
      const int stride = std::max(1, o_.point_stride);
      for (int i = cb; i < ce; i += stride) {
        const RawPoint& p = pts[idx[i]];
        ContourPoint cp;
        cp.position = p.position;
        cp.normal = p.normal;
        cp.contour_id = contour_id;
        cp.line_id = line_id;
        cp.confidence = p.confidence;
        out.points.push_back(cp);
      }
    }
    if (any) ++contour_id;
  }
  return out;
}

}  // namespace lessmap
