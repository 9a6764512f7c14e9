// Local mapping (DESIGN.md section 8, paper III-E): frames with poses become keyframes.
// A keyframe starts when motion since the last exceeds a threshold; every frame's lines,
// moved into the keyframe frame, join the keyframe's batches (log-odds by eq. (6)); the ground
// the frames saw (not occluded) accumulates in an observed-area mask for the server's negative
// evidence. Used by the first-visit map builder (poses from odometry) and by the vehicle's
// map update during localization (poses in the map frame).
//
// Frames: poses are `frame_from_body` in one fixed frame F (odometry or world); keyframe
// lines are in the keyframe frame K. Thread safety: not thread safe.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include <opencv2/core.hpp>

#include "common/frontend/bev.h"
#include "common/fusion/line_batch.h"
#include "common/geometry/features.h"
#include "common/geometry/se2.h"
#include "common/map/keyframe.h"

namespace lessmap {

struct LocalMapperOptions {
  double keyframe_distance_m = 2.0;
  double keyframe_angle_rad = 0.35;
  AssociationOptions association;
  double observed_cell_m = 0.5;        // observed-area mask resolution
  double observed_min_fraction = 0.7;  // of a coarse cell's BEV cells seen as ground or paint
  double point_spacing_m = 0.05;       // points sampled along fused lines (loop closure)
};

// A closed keyframe: its pose in F, fused batches in K, and sampled points along them.
struct LocalKeyframe {
  int64_t timestamp_ns = 0;
  SE2 frame_from_keyframe;
  std::vector<LineBatch> batches;
  std::vector<ContourPoint> points;           // K, for registration as a source
  std::vector<Eigen::Vector2d> observed_cells;  // centres of seen coarse cells, K

  std::vector<LineFeature> FusedLines() const;
  // The keyframe as an upload: world pose = `world_from_frame` * frame_from_keyframe.
  MapKeyframe ToMapKeyframe(uint64_t id, const SE2& world_from_frame, const Eigen::Matrix3d& covariance,
                            bool valid, double observed_cell_m) const;
};

// Seen coarse cells of one frame's bird's-eye label image, as body-frame cell centres.
std::vector<Eigen::Vector2d> ObservedCells(const cv::Mat& bev_label, const BevGrid& grid,
                                           double cell_m, double min_fraction);

class LocalMapper {
 public:
  explicit LocalMapper(LocalMapperOptions options = {}) : options_(options) {}

  // Adds a frame with its pose in F and (optionally) its observed body-frame cells. Returns
  // the keyframe this frame closed, if it started a new one.
  std::optional<LocalKeyframe> AddFrame(const FrameFeatures& frame, const SE2& frame_from_body,
                                        const std::vector<Eigen::Vector2d>& observed_cells = {});
  // Closes the open keyframe.
  std::optional<LocalKeyframe> Flush();

  bool has_open_keyframe() const { return open_ != nullptr; }
  // The open keyframe's pose and the body pose relative to it (for trajectories).
  const SE2& open_keyframe_pose() const { return open_->frame_from_keyframe; }
  const LocalMapperOptions& options() const { return options_; }

 private:
  struct Open {
    int64_t timestamp_ns;
    SE2 frame_from_keyframe;
    std::unique_ptr<KeyframeBatcher> batcher;
    std::vector<Eigen::Vector2d> observed;  // K, may repeat; deduplicated on close
  };
  LocalKeyframe Close();

  LocalMapperOptions options_;
  std::unique_ptr<Open> open_;
};

}  // namespace lessmap
