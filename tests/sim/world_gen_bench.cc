// GenerateWorld / RasterizeWorld timing for a small lot and a 120 m x 80 m class lot.
#include <benchmark/benchmark.h>

#include "tests/sim/world_gen.h"

namespace lessmap::sim {
namespace {

void BM_GenerateWorld(benchmark::State& state) {
  WorldOptions o;
  o.slot_rows = static_cast<int>(state.range(0));
  o.slots_per_row = static_cast<int>(state.range(1));
  double area = 0;
  for (auto _ : state) {
    auto w = GenerateWorld(o);
    if (!w.ok()) state.SkipWithError(std::string(w.status().message()).c_str());
    area = w->bounds.volume();
    benchmark::DoNotOptimize(w->albedo.data);
  }
  state.counters["area_m2"] = area;
}
// 4 x 20 is the default lot; 8 x 44 is about 125 m x 80 m (6000 x 4000 px at 2 cm).
BENCHMARK(BM_GenerateWorld)->Args({4, 20})->Args({8, 44})->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace lessmap::sim

BENCHMARK_MAIN();
