// Batches of line observations (DESIGN.md section 8, paper III-E): observations of one
// marking edge, found by the one association test (CanMerge), fused into one line whose
// confidence is log-odds by eq. (6). Used by keyframe local mapping (observations = frame
// lines in keyframe coordinates), by global map assembly (observations = keyframe batches in
// the world, each a weighted vote), and through FuseLines() by the server's merge.
//
// Frames: all lines of one batcher are in one frame. Thread safety: not thread safe.
#pragma once

#include <cstdint>
#include <unordered_map>
#include <vector>

#include "common/fusion/line_association.h"
#include "common/geometry/features.h"

namespace lessmap {

// Confidence-weighted fusion of two observations of one edge: direction and offset are the
// weighted means (about the weighted centroid), the extent covers both, the normal keeps the
// side of `a`. Other attributes come from `a`.
LineFeature FuseLines(const LineFeature& a, double weight_a, const LineFeature& b, double weight_b);

struct LineBatch {
  LineFeature fused;      // the batch's line; confidence = mean of the best members
  double log_odds = 0.0;  // eq. (6): sum over observations
  int32_t observations = 0;
};

struct BatchOptions {
  int best_members = 5;  // the fused geometry averages this many best-observed members
};

class KeyframeBatcher {
 public:
  explicit KeyframeBatcher(AssociationOptions association = {}, BatchOptions options = {});

  // One observation with its confidence c: adds log(c / (1 - c)) (c clamped), eq. (6).
  void Add(const LineFeature& line);
  // An already fused observation (e.g. a keyframe batch) with its own log-odds and count.
  void AddWeighted(const LineFeature& line, double log_odds, int32_t observations);

  std::vector<LineBatch> batches() const;
  size_t size() const { return batches_.size(); }
  // Contour-like points sampled every `spacing_m` along the fused lines, with the line's
  // normal and confidence, so a keyframe can be a registration source (loop closure).
  std::vector<ContourPoint> SamplePoints(double spacing_m = 0.05) const;

 private:
  struct Member {
    LineFeature line;
    double weight;
  };
  struct Batch {
    LineBatch out;
    std::vector<Member> best;           // by weight, descending
    std::vector<Eigen::Vector2d> ends;  // every member's endpoints: the extent
    double label_weight[8] = {0};
  };
  void Insert(const LineFeature& line, double log_odds, int32_t observations, double weight);
  void Refit(Batch* b) const;
  void IndexBatch(int id);
  std::vector<int64_t> CellsOf(const LineFeature& l) const;

  AssociationOptions association_;
  BatchOptions options_;
  std::vector<Batch> batches_;
  // Coarse grid over batch extents: candidate batches for a new line.
  double cell_m_ = 2.0;
  std::unordered_map<int64_t, std::vector<int>> grid_;
  mutable std::vector<int> stamp_;
  mutable int stamp_value_ = 0;
};

}  // namespace lessmap
