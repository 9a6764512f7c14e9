// Render speed of the camera simulator: one synchronized 4 x 640x480 frame (RGB + labels)
// of a generated lot (GenerateWorld defaults), the vehicle driving along an aisle with cars
// parked beside it. Budget (DESIGN.md section 4): <= 10 ms median.
//
//   build/bin/render_bench --benchmark_counters_tabular=true
//
// Counters: median_ms (wall time per frame, the budget's figure), min_ms, p90_ms, and
// cpu_ms (median CPU time of all threads per frame).
//
// Arguments: threads (1, 2) and the preset index (PresetNames()).
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <vector>

#include <benchmark/benchmark.h>

#include "tests/sim/camera_rig.h"
#include "tests/sim/renderer.h"
#include "tests/sim/world_gen.h"

namespace lessmap::sim {
namespace {

const World& BenchWorld() {
  static const World* world = [] {
    auto w = GenerateWorld(WorldOptions{});
    if (!w.ok()) {
      std::fprintf(stderr, "GenerateWorld failed: %s\n", w.status().ToString().c_str());
      std::abort();
    }
    return new World(*std::move(w));
  }();
  return *world;
}

// Poses every 0.5 m along the longest aisle.
std::vector<Eigen::Isometry3d> AislePoses(const World& world) {
  const std::vector<Eigen::Vector2d>* best = nullptr;
  double best_len = 0.0;
  for (const auto& a : world.aisles) {
    double len = 0.0;
    for (size_t i = 1; i < a.size(); ++i) len += (a[i] - a[i - 1]).norm();
    if (len > best_len) best_len = len, best = &a;
  }
  std::vector<Eigen::Isometry3d> poses;
  if (best == nullptr) return {Eigen::Isometry3d::Identity()};
  for (size_t i = 1; i < best->size(); ++i) {
    const Eigen::Vector2d a = (*best)[i - 1], b = (*best)[i];
    const double yaw = std::atan2((b - a).y(), (b - a).x());
    for (double s = 0.0; s < (b - a).norm(); s += 0.5) {
      Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
      p.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
      p.translation() << (a + (b - a).normalized() * s).x(), (a + (b - a).normalized() * s).y(), 0.0;
      poses.push_back(p);
    }
  }
  return poses;
}

void BM_RenderFrame(benchmark::State& state) {
  const World& world = BenchWorld();
  auto rig = MakeSurroundRig(640, 480);
  RenderOptions opt;
  opt.num_threads = static_cast<int>(state.range(0));
  opt.preset = PresetNames()[state.range(1)];
  auto renderer = Renderer::Create(*rig, &world, opt);
  if (!renderer.ok()) {
    state.SkipWithError(std::string(renderer.status().message()).c_str());
    return;
  }
  const auto poses = AislePoses(world);
  std::vector<cv::Mat> bgr, labels;
  std::vector<double> ms, cpu_ms;
  auto process_cpu_ms = [] {
    timespec ts;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return ts.tv_sec * 1e3 + ts.tv_nsec * 1e-6;
  };
  size_t i = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = process_cpu_ms();
    renderer->Render(poses[i % poses.size()], static_cast<int64_t>(i), &bgr, &labels);
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    cpu_ms.push_back(process_cpu_ms() - c0);
    benchmark::DoNotOptimize(bgr[0].data);
    ++i;
  }
  std::sort(ms.begin(), ms.end());
  state.counters["median_ms"] = ms[ms.size() / 2];
  state.counters["min_ms"] = ms.front();  // the least disturbed by other load
  state.counters["p90_ms"] = ms[ms.size() * 9 / 10];
  // CPU time of all threads per frame: the work, less disturbed by a loaded machine than the
  // wall time (which includes waiting for a core).
  std::sort(cpu_ms.begin(), cpu_ms.end());
  state.counters["cpu_ms"] = cpu_ms[cpu_ms.size() / 2];
  state.counters["frames"] = static_cast<double>(ms.size());
  state.SetLabel(opt.preset);
}
BENCHMARK(BM_RenderFrame)
    ->ArgsProduct({{1, 2}, {0, 1, 2, 3}})
    ->ArgNames({"threads", "preset"})
    ->Unit(benchmark::kMillisecond)
    ->MinTime(2.0);

}  // namespace
}  // namespace lessmap::sim

BENCHMARK_MAIN();
