// Local mapping (DESIGN.md section 8, paper III-E): frames with poses become keyframes.
// A keyframe starts when motion since the last exceeds a threshold; every frame's lines,
// moved into the keyframe frame, join the keyframe's batches (log-odds by eq. (6)); the ground
// the frames saw (not occluded) accumulates in an observed-area mask for the server's negative
// evidence. The same masks give each batch negative evidence within its keyframe: every frame
// that saw the batch's middle and found no line there subtracts `miss_log_odds`, so a false
// line the front end finds in a few of the frames that see its place (glare beside a parked
// car's shadow, the rim of a stain) loses the votes a marking edge keeps. Used by the
// first-visit map builder (poses from odometry) and by the vehicle's map update during
// localization (poses in the map frame).
//
// Frames: poses are `frame_from_body` in one fixed frame F (odometry or world); keyframe
// lines are in the keyframe frame K. Thread safety: not thread safe.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <unordered_map>
#include <vector>

#include <opencv2/core.hpp>

#include "common/frontend/bev.h"
#include "common/frontend/front_end.h"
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
  // Log-odds subtracted per frame whose observed cells hold a batch's middle but none of whose
  // lines passes within `miss_radius_m` of it with a normal within `miss_max_normal_angle_rad`
  // (0: positive evidence only). Frames without observed cells give no negative evidence. Not
  // batch membership: one edge split over two batches is still seen by every frame. The miss
  // weighs by the cell's eq. (4) confidence, from none at `miss_confidence_zero` (the
  // stitcher's threshold, where the front end finds edges least reliably) to all at
  // `miss_confidence_full`.
  double miss_log_odds = 2.0;
  double miss_confidence_zero = 0.5;
  double miss_confidence_full = 0.95;
  double miss_radius_m = 0.12;
  double miss_max_normal_angle_rad = 0.55;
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

// A coarse cell of ground one frame saw: its centre in B and the mean eq. (4) confidence of
// its bird's-eye cells (1 when no confidence image is given).
struct ObservedCell {
  Eigen::Vector2d centre;
  float confidence = 1.f;
};

// Seen coarse cells of one frame's bird's-eye label image; `confidence` (optional) is the
// stitcher's per-cell confidence (BevStitcher::confidence()).
std::vector<ObservedCell> ObservedCells(const cv::Mat& bev_label, const BevGrid& grid, double cell_m,
                                        double min_fraction, const cv::Mat& confidence = {});
// The same for the front end's last frame, with its confidence, at the mapper's resolution:
// what every caller of LocalMapper::AddFrame passes.
std::vector<ObservedCell> ObservedCells(const FrontEnd& front_end, const LocalMapperOptions& options);

class LocalMapper {
 public:
  explicit LocalMapper(LocalMapperOptions options = {}) : options_(options) {}

  // Adds a frame with its pose in F and (optionally) its observed body-frame cells. Returns
  // the keyframe this frame closed, if it started a new one.
  std::optional<LocalKeyframe> AddFrame(const FrameFeatures& frame, const SE2& frame_from_body,
                                        const std::vector<ObservedCell>& observed_cells = {});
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
    // Per frame with observed cells: its pose, its seen coarse cells (keys of their centres) and
    // its lines, for the negative evidence on close.
    struct View {
      SE2 body_from_kf;
      Eigen::Vector2d origin;  // a cell centre: the lattice of the keys
      std::unordered_map<int64_t, float> cells;  // key -> confidence
      std::vector<LineFeature> lines;  // K
    };
    std::vector<View> views;
  };
  LocalKeyframe Close();

  LocalMapperOptions options_;
  std::unique_ptr<Open> open_;
};

}  // namespace lessmap
