// Front-end speed (DESIGN.md section 19: <= 8 ms median per four-camera 640x480 frame on one
// core): FrontEnd::Process with the classical segmenter, RGB to lines, single thread.
// The frame is rendered from a synthetic parking aisle through the fisheye rig.
#include <benchmark/benchmark.h>
#include <opencv2/core.hpp>

#include "common/frontend/front_end.h"
#include "common/frontend/test_scene.h"

namespace lessmap {
namespace {

// state.range(0) != 0: a tilted body (0.3 deg pitch, -0.2 deg roll), so the remap tables are
// rebuilt from the per-cell attitude Jacobians every frame (the cost of attitude compensation).
void BM_FrontEndProcess(benchmark::State& state) {
  cv::setNumThreads(1);
  const Rig rig = testing::MakeTestRig();
  const auto texture = testing::ParkingTexture(testing::ParkingStripes());
  std::vector<cv::Mat> images;
  for (size_t i = 0; i < rig.cameras.size(); ++i)
    images.push_back(testing::RenderCamera(rig.cameras[i], texture, 2.0, i + 1));
  auto fe = FrontEnd::Create(rig, {}, CreateClassicalSegmenter({}));
  if (!fe.ok()) {
    state.SkipWithError(std::string(fe.status().message()).c_str());
    return;
  }
  size_t points = 0, lines = 0;
  BodyAttitude attitude;
  if (state.range(0) != 0) {
    attitude.pitch_rad = 0.3 * M_PI / 180;
    attitude.roll_rad = -0.2 * M_PI / 180;
  }
  for (auto _ : state) {
    auto f = fe->Process(images, 0, attitude);
    benchmark::DoNotOptimize(f);
    points = f->points.size();
    lines = f->lines.size();
  }
  state.counters["points"] = static_cast<double>(points);
  state.counters["lines"] = static_cast<double>(lines);
}
BENCHMARK(BM_FrontEndProcess)->Arg(0)->Arg(1)->ArgName("tilted")->Unit(benchmark::kMillisecond)->MinTime(1.0);

}  // namespace
}  // namespace lessmap

BENCHMARK_MAIN();
