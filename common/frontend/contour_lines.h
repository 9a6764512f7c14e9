// Contour parameterization (paper section III-C, DESIGN.md section 5.5): from a stitched
// bird's-eye label image to contour points with outward normals and fitted line features.
//
//   1. border following (cv::findContours) on the paint mask; small or unconfident
//      contours are dropped; a contour's class is the majority label of its cells;
//   2. per contour point: position in B (half a cell outward, where the paint edge lies),
//      tangent from a short window along the contour, normal from inside to outside;
//      points next to unknown or occluder cells are artificial (field-of-view cuts and
//      occluder boundaries) and dropped, which breaks the contour into runs;
//   3. region growing along each run: consecutive points whose normals agree with the
//      cluster's mean normal form one line cluster (corners split, closed contours wrap);
//      curved clusters are split where the fit is worst;
//   4. per cluster a PCA line fit: centroid and direction, endpoints from the extreme
//      projections, confidence = mean point confidence, fit RMS.
//
// Thread safety: ContourLineExtractor keeps scratch buffers; one instance per thread.
#pragma once

#include <vector>

#include <opencv2/core.hpp>

#include "common/frontend/bev.h"
#include "common/geometry/features.h"

namespace lessmap {

struct ContourOptions {
  double min_contour_area_m2 = 0.01;     // smaller paint blobs (and holes) are noise
  double min_contour_confidence = 0.4;   // mean eq. (4) confidence of a contour
  int tangent_half_window = 3;           // contour points each side for the tangent
  double max_normal_deviation_rad = 0.35;  // ~20 deg from the cluster's mean normal
  int min_cluster_points = 8;            // ~20 cm at 2.5 cm cells
  double max_fit_rms_m = 0.02;           // a worse cluster is split at its worst point
  int artificial_radius_cells = 2;       // unknown / occluder cells this close: artificial
  int point_stride = 1;                  // keep every n-th clustered point in the output
};

class ContourLineExtractor {
 public:
  explicit ContourLineExtractor(const ContourOptions& options = {}) : o_(options) {}

  // `label`: CV_8U Label grid; `confidence`: CV_32F per cell. Output in B, metres.
  FrameFeatures Extract(const cv::Mat& label, const cv::Mat& confidence, const BevGrid& grid);

 private:
  ContourOptions o_;
  cv::Mat paint_, bad_;
};

}  // namespace lessmap
