// Ground-marking feature types shared by the front end, registration, mapping and the server.
// All positions are metres in the frame named by the container (body frame B for a camera
// frame's features, keyframe or world frame for maps). Normals are unit vectors pointing from
// the marking's inside to its outside.
#pragma once

#include <cstdint>
#include <vector>

#include <Eigen/Core>

namespace lessmap {

// Per-pixel / per-cell semantic label. The values are the label-mask PNG encoding.
enum class Label : uint8_t {
  kInvalid = 0,      // not ground: above the horizon, out of range, no data
  kGround = 1,       // free, unpainted ground
  kWhitePaint = 2,   // white marking
  kYellowPaint = 3,  // yellow marking
  kOther = 4,        // occluder (car, pillar) or unknown object
};
inline bool IsMarking(Label l) { return l == Label::kWhitePaint || l == Label::kYellowPaint; }

// One point of a marking contour (paper: P_b^t).
struct ContourPoint {
  Eigen::Vector2d position = Eigen::Vector2d::Zero();
  Eigen::Vector2d normal = Eigen::Vector2d::UnitX();  // outward contour normal
  int32_t contour_id = -1;
  int32_t line_id = -1;  // index into the frame's lines, -1 if unclustered
  float confidence = 0.f;  // eq. (4), in [0, 1]
};

// A line feature fitted to one cluster of contour points (paper: l_i).
struct LineFeature {
  Eigen::Vector2d p0 = Eigen::Vector2d::Zero();  // endpoints
  Eigen::Vector2d p1 = Eigen::Vector2d::Zero();
  Eigen::Vector2d normal = Eigen::Vector2d::UnitY();  // unit, outward from the marking
  Label label = Label::kWhitePaint;
  int32_t contour_id = -1;
  float confidence = 0.f;  // mean point confidence
  int32_t point_count = 0;
  float fit_rms = 0.f;  // metres

  double Length() const { return (p1 - p0).norm(); }
  Eigen::Vector2d Direction() const { return (p1 - p0).normalized(); }
  Eigen::Vector2d Midpoint() const { return 0.5 * (p0 + p1); }
  // Signed distance of `p` from the infinite line, positive on the normal side.
  double SignedDistance(const Eigen::Vector2d& p) const { return normal.dot(p - p0); }
};

// The features of one camera frame in body coordinates.
struct FrameFeatures {
  int64_t timestamp_ns = 0;
  std::vector<ContourPoint> points;
  std::vector<LineFeature> lines;
};

}  // namespace lessmap
