#include "common/eval/frontend_eval.h"

#include <gtest/gtest.h>

#include "common/frontend/test_scene.h"

namespace lessmap {
namespace {

LineFeature Line(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& normal) {
  LineFeature l;
  l.p0 = a;
  l.p1 = b;
  l.normal = normal;
  return l;
}

// One true edge ahead of the car. A line on it (in the front camera's cells) is correct, a
// line beside the car where no paint is (the left camera's) is not, and one on the edge with
// its normal reversed is not: precision overall and per owner camera.
TEST(FrontEndEvalTest, PrecisionOverallAndPerCamera) {
  const Rig rig = testing::MakeTestRig();
  auto stitcher = BevStitcher::Create(rig, BevGridOptions{}, IpmOptions{}, StitchOptions{});
  ASSERT_TRUE(stitcher.ok()) << stitcher.status();
  GroundTruth gt;
  MarkingEdge e;
  e.a = {5.0, -1.0};
  e.b = {5.0, 1.0};
  e.normal = {1.0, 0.0};
  gt.edges.push_back(e);
  const int front = stitcher->OwnerAt({5.0, 0.0}), left = stitcher->OwnerAt({1.0, 2.5});
  ASSERT_GE(front, 0);
  ASSERT_GE(left, 0);
  ASSERT_NE(front, left);
  FrontEndEvaluator eval(gt, *stitcher, rig, StitchOptions{});
  FrameFeatures f;
  f.lines.push_back(Line({5.01, -0.5}, {5.01, 0.5}, {1.0, 0.0}));  // 1 m, 1 cm off: correct
  f.lines.push_back(Line({0.5, 2.5}, {1.5, 2.5}, {0.0, 1.0}));     // 1 m, no paint there
  const FrontEndScore s = eval.AddFrame(f, SE2());
  EXPECT_NEAR(s.extracted_m, 2.0, 1e-6);
  EXPECT_NEAR(s.precision(), 0.5, 1e-6);
  EXPECT_NEAR(s.camera_precision(front), 1.0, 1e-6);
  EXPECT_NEAR(s.extracted_camera_m[left], 1.0, 1e-6);
  EXPECT_NEAR(s.camera_precision(left), 0.0, 1e-6);
  EXPECT_NEAR(s.false_fraction(), 0.5, 1e-6);
  // The same edge with its normal pointing into the paint: near an edge, but not correct.
  FrameFeatures g;
  g.lines.push_back(Line({5.0, -0.5}, {5.0, 0.5}, {-1.0, 0.0}));
  const FrontEndScore t = eval.AddFrame(g, SE2());
  EXPECT_NEAR(t.camera_precision(front), 0.0, 1e-6);
  EXPECT_NEAR(t.off_edge_fraction(), 0.0, 1e-6);
  // The total adds both frames.
  EXPECT_EQ(eval.total().frames, 2);
  EXPECT_NEAR(eval.total().camera_precision(front), 0.5, 1e-6);
}

// Off-edge lines split by where they lie: along the vehicle footprint's side (a view cut,
// no camera sees under the car) and along a parked car's outline they are artificial edges;
// in open ground beside the car they are false paint, not artificial.
TEST(FrontEndEvalTest, ArtificialEdgesLieOnViewOrOccluderBoundaries) {
  const Rig rig = testing::MakeTestRig();
  const StitchOptions stitch;
  auto stitcher = BevStitcher::Create(rig, BevGridOptions{}, IpmOptions{}, stitch);
  ASSERT_TRUE(stitcher.ok()) << stitcher.status();
  GroundTruth gt;
  MarkingEdge e;  // far from every line below
  e.a = {5.0, -1.0};
  e.b = {5.0, 1.0};
  e.normal = {1.0, 0.0};
  gt.edges.push_back(e);
  GroundTruthOccluder car;  // a parked car right of the vehicle, 2 m out
  car.polygon = {{0.0, -4.0}, {3.0, -4.0}, {3.0, -3.0}, {0.0, -3.0}};
  car.height_m = 1.5;
  gt.occluders.push_back(car);
  FrontEndEvaluator eval(gt, *stitcher, rig, stitch);
  const double side = stitch.footprint_y_half_m + 0.03;
  FrameFeatures footprint, outline, open;
  footprint.lines.push_back(Line({0.5, side}, {1.5, side}, {0.0, 1.0}));
  outline.lines.push_back(Line({0.5, -2.97}, {1.5, -2.97}, {0.0, 1.0}));
  open.lines.push_back(Line({0.5, 2.5}, {1.5, 2.5}, {0.0, 1.0}));
  for (const FrameFeatures* f : {&footprint, &outline}) {
    const FrontEndScore s = eval.AddFrame(*f, SE2());
    EXPECT_NEAR(s.off_edge_fraction(), 1.0, 1e-6);
    EXPECT_NEAR(s.artificial_edge_fraction(), 1.0, 1e-6);
  }
  const FrontEndScore s = eval.AddFrame(open, SE2());
  EXPECT_NEAR(s.off_edge_fraction(), 1.0, 1e-6);
  EXPECT_NEAR(s.false_fraction(), 1.0, 1e-6);
  EXPECT_NEAR(s.artificial_edge_fraction(), 0.0, 1e-6);
  // The same open-ground line as a true edge: on an edge, so neither.
  GroundTruth gt2 = gt;
  MarkingEdge on;
  on.a = {0.0, 2.5};
  on.b = {2.0, 2.5};
  on.normal = {0.0, 1.0};
  gt2.edges.push_back(on);
  FrontEndEvaluator eval2(gt2, *stitcher, rig, stitch);
  const FrontEndScore t = eval2.AddFrame(open, SE2());
  EXPECT_NEAR(t.off_edge_fraction(), 0.0, 1e-6);
  EXPECT_NEAR(t.artificial_edge_fraction(), 0.0, 1e-6);
}

}  // namespace
}  // namespace lessmap
