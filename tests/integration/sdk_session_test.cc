// The public SDK facade end to end: a simulated drive builds a map on the real server (from
// ground-truth poses), then a Session localizes on it from rendered pixels with map update
// on (uploads land), and a restarted Session without the server localizes from the disk
// tile cache with map_from_cache_only.
#include <cmath>
#include <cstdio>

#include "client_sdk/mapping/local_mapper.h"
#include "client_sdk/net/map_client.h"
#include "client_sdk/net/proto_convert.h"
#include "client_sdk/net/upload_queue.h"
#include "common/frontend/front_end.h"
#include "lessmap/session.h"
#include "tests/integration/sdk_test_util.h"
#include "tests/sim/scenario.h"

namespace lessmap::testing {
namespace {

using std::chrono::milliseconds;

constexpr int kMaxFrames = 120;

std::unique_ptr<sim::SimVehicle> Vehicle() {
  sim::ScenarioOptions o;
  o.seed = 7;
  o.route_length_m = 60;
  o.car_density = 0.2;
  o.render_threads = 2;
  o.write_labels = false;
  auto v = sim::SimVehicle::Create(o);
  EXPECT_TRUE(v.ok()) << v.status();
  return v.ok() ? std::move(*v) : nullptr;
}

SE2 Planar(const Eigen::Isometry3d& p) { return SE2::FromIsometry3(p); }

// Keyframes of the drive from ground-truth poses, uploaded twice (publishes the lines).
// Keyframes that start within `moved_first_m` of the drive's start are moved by `moved_by`
// (world frame): a map whose start area is where it was before a repaint.
void BuildMapOnServer(const sim::SimVehicle& v, SdkServer* srv, int frames, double moved_first_m = 0.0,
                      const Eigen::Vector2d& moved_by = Eigen::Vector2d::Zero()) {
  SegmenterOptions so;
  auto seg = CreateSegmenter(so);
  ASSERT_TRUE(seg.ok());
  auto fe = FrontEnd::Create(v.calibration(), FrontEndOptions(), std::move(*seg));
  ASSERT_TRUE(fe.ok()) << fe.status();
  LocalMapper mapper;
  std::vector<MapKeyframe> keyframes;
  const Eigen::Vector2d start = Planar(v.RenderFrame(0).world_from_body).translation();
  auto add = [&](const LocalKeyframe& kf) {
    const bool moved = (kf.frame_from_keyframe.translation() - start).norm() < moved_first_m;
    keyframes.push_back(kf.ToMapKeyframe(keyframes.size() + 1, moved ? SE2(moved_by, 0.0) : SE2::Identity(),
                                         Eigen::Matrix3d::Identity() * 1e-4, true,
                                         mapper.options().observed_cell_m));
  };
  size_t imu = 0, wheel = 0;
  for (int i = 0; i < frames; ++i) {
    const sim::SimFrame f = v.RenderFrame(i);
    // The body attitude from the IMU and wheels, as the session's front end has it.
    for (; imu < v.imu().size() && v.imu()[imu].timestamp_ns <= f.timestamp_ns; ++imu) fe->AddImu(v.imu()[imu]);
    for (; wheel < v.wheels().size() && v.wheels()[wheel].timestamp_ns <= f.timestamp_ns; ++wheel)
      fe->AddWheel(v.wheels()[wheel]);
    auto features = fe->Process(f.images, f.timestamp_ns);
    ASSERT_TRUE(features.ok());
    if (auto kf = mapper.AddFrame(*features, Planar(f.world_from_body), ObservedCells(*fe, mapper.options())))
      add(*kf);
  }
  if (auto kf = mapper.Flush()) add(*kf);
  ASSERT_FALSE(keyframes.empty());
  net::MapClient client({srv->address, srv->car_token});
  net::UploadSender send = net::MakeServerSender(&client, milliseconds(20000));
  for (int pass = 0; pass < 2; ++pass) {
    for (size_t k = 0; k < keyframes.size(); k += 8) {
      std::vector<MapKeyframe> batch(keyframes.begin() + k,
                                     keyframes.begin() + std::min(keyframes.size(), k + 8));
      auto r = send(net::MakeUploadRequest("map-" + std::to_string(pass) + "-" + std::to_string(k),
                                           "car-1", "lot", 0, batch));
      ASSERT_TRUE(r.ok()) << r.status();
    }
  }
}

// A session on the server's map with map update on, from a coarse hint near the drive's start.
sdk::SessionOptions MapUpdateSession(const SdkServer& srv, const sim::SimVehicle& v) {
  sdk::SessionOptions o;
  o.calibration_dir = srv.dir + "/calib";
  o.server = {srv.address, srv.car_token, "lot", 0, srv.dir + "/tiles"};
  o.vehicle_id = "car-1";
  const SE2 start = Planar(v.RenderFrame(0).world_from_body);
  o.initial_x = start.x() + 0.8;  // a coarse hint
  o.initial_y = start.y() - 0.5;
  o.initial_yaw = start.yaw() + 0.05;
  o.map_update = true;
  o.queue_dir = srv.dir + "/queue";
  o.keyframes_per_upload = 3;
  return o;
}

struct DriveResult {
  int frames = 0, localized = 0, from_cache = 0;
  double sum_sq = 0.0, max_err = 0.0;
  double last_err = 0.0;  // of the last LOCALIZED frame
  std::vector<double> frame_ms;
};

DriveResult Drive(sdk::Session* s, const sim::SimVehicle& v, int frames) {
  DriveResult out;
  size_t imu = 0, wheel = 0;
  int callbacks = 0;
  s->SetPoseCallback([&](const sdk::Pose&) { ++callbacks; });
  for (int i = 0; i < frames; ++i) {
    const sim::SimFrame f = v.RenderFrame(i);
    for (; imu < v.imu().size() && v.imu()[imu].timestamp_ns <= f.timestamp_ns; ++imu) {
      const ImuSample& m = v.imu()[imu];
      EXPECT_TRUE(s->AddImu(m.timestamp_ns, {m.gyro_radps.x(), m.gyro_radps.y(), m.gyro_radps.z()},
                            {m.accel_mps2.x(), m.accel_mps2.y(), m.accel_mps2.z()}).ok());
    }
    for (; wheel < v.wheels().size() && v.wheels()[wheel].timestamp_ns <= f.timestamp_ns; ++wheel)
      EXPECT_TRUE(s->AddWheel(v.wheels()[wheel].timestamp_ns, v.wheels()[wheel].speed_mps).ok());
    auto pose = s->AddFrame(f.timestamp_ns, f.images);
    EXPECT_TRUE(pose.ok()) << pose.status();
    if (!pose.ok()) break;
    out.frame_ms.push_back(s->stats().last_frame_ms);
    ++out.frames;
    out.from_cache += pose->map_from_cache_only;
    if (pose->status != sdk::PoseStatus::kLocalized) continue;
    ++out.localized;
    const SE2 gt = Planar(f.world_from_body);
    const double e = std::hypot(pose->x - gt.x(), pose->y - gt.y());
    out.sum_sq += e * e;
    out.max_err = std::max(out.max_err, e);
    out.last_err = e;
  }
  EXPECT_EQ(callbacks, out.frames);
  EXPECT_TRUE(s->LatestPose().has_value());
  return out;
}

TEST(SdkSession, LocalizesWithMapUpdateThenOfflineFromCache) {
  auto v = Vehicle();
  ASSERT_NE(v, nullptr);
  const int frames = static_cast<int>(std::min<int64_t>(kMaxFrames, v->num_frames()));
  SdkServer srv;
  srv.Start("sdk_session");
  ASSERT_TRUE(WriteRig(v->calibration(), srv.dir + "/calib").ok());
  BuildMapOnServer(*v, &srv, frames);
  const int64_t map_uploads = srv.Stats().uploads();

  sdk::SessionOptions o = MapUpdateSession(srv, *v);
  {
    auto s = sdk::Session::Create(o);
    ASSERT_TRUE(s.ok()) << s.status();
    const DriveResult r = Drive(s->get(), *v, frames);
    ASSERT_TRUE((*s)->Flush(milliseconds(30000)).ok());
    const sdk::SessionStats st = (*s)->stats();
    std::vector<double> ms = r.frame_ms;
    std::sort(ms.begin(), ms.end());
    std::printf("online: %d/%d frames LOCALIZED, RMSE %.3f m, max %.3f m, frame median %.1f ms, "
                "%lld keyframes in %lld uploads, %zu cached tiles\n",
                r.localized, r.frames, std::sqrt(r.sum_sq / std::max(1, r.localized)), r.max_err,
                ms[ms.size() / 2], static_cast<long long>(st.keyframes),
                static_cast<long long>(st.uploads_enqueued), st.cached_tiles);
    std::fflush(stdout);
    EXPECT_GE(r.localized, r.frames * 8 / 10);
    EXPECT_LE(std::sqrt(r.sum_sq / std::max(1, r.localized)), 0.10);
    EXPECT_EQ(r.from_cache, 0);
    EXPECT_GT(st.keyframes, 0);
    EXPECT_EQ(st.uploads_acked, st.uploads_enqueued);
    EXPECT_EQ(st.uploads_pending, 0u);
    EXPECT_EQ(srv.Stats().uploads(), map_uploads + st.uploads_enqueued);
  }

  // Restart without the server: the disk cache localizes.
  srv.server->Stop();
  o.map_update = false;
  auto s = sdk::Session::Create(o);
  ASSERT_TRUE(s.ok()) << s.status();
  const DriveResult r = Drive(s->get(), *v, 40);
  std::printf("offline: %d/%d frames LOCALIZED from cache, max %.3f m\n", r.localized, r.frames, r.max_err);
  std::fflush(stdout);
  EXPECT_EQ(r.from_cache, r.frames);
  EXPECT_GE(r.localized, r.frames * 8 / 10);
  EXPECT_LE(r.max_err, 0.2);
}

// A start on a look-alike: the map's first 8 m lie 1.9 m further along the drive (where they
// were before a repaint, say), so the start view matches the map ahead of the vehicle. The
// localizer takes it and keeps it along the aisle (its lines do not fix the position along
// it), loses the map in the turn at its end, withdraws the start-up 3 m later and finds the
// true place in the same frame (fleet lot 3, tests/bench/RESULTS.md, session 15). The
// keyframes built from the look-alike are dropped, not uploaded.
TEST(SdkSession, AStartUpOnALookAlikeUploadsNothingFromIt) {
  auto v = Vehicle();
  ASSERT_NE(v, nullptr);
  const int frames = static_cast<int>(std::min<int64_t>(kMaxFrames, v->num_frames()));
  SdkServer srv;
  srv.Start("sdk_lookalike");
  ASSERT_TRUE(WriteRig(v->calibration(), srv.dir + "/calib").ok());
  const SE2 start = Planar(v->RenderFrame(0).world_from_body);
  BuildMapOnServer(*v, &srv, frames, 8.0, start.Rotate(Eigen::Vector2d(1.9, 0.0)));

  auto s = sdk::Session::Create(MapUpdateSession(srv, *v));
  ASSERT_TRUE(s.ok()) << s.status();
  const DriveResult r = Drive(s->get(), *v, frames);
  ASSERT_TRUE((*s)->Flush(milliseconds(30000)).ok());
  const sdk::SessionStats st = (*s)->stats();
  std::printf("look-alike start: %d/%d frames LOCALIZED, max %.3f m, %lld keyframes queued, %lld withdrawn\n",
              r.localized, r.frames, r.max_err, static_cast<long long>(st.keyframes),
              static_cast<long long>(st.keyframes_withdrawn));
  std::fflush(stdout);
  EXPECT_GT(r.max_err, 1.0) << "the look-alike start this test needs";
  EXPECT_LT(r.last_err, 0.1) << "the start-up that replaced the look-alike";
  EXPECT_GT(st.keyframes_withdrawn, 0);
  EXPECT_EQ(st.uploads_acked, st.uploads_enqueued);
}

TEST(SdkSession, CreateNamesTheBadInput) {
  sdk::SessionOptions o;
  o.calibration_dir = "/nonexistent/calib";
  o.map_file = "/nonexistent/map.lmap";
  auto s = sdk::Session::Create(o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.status().message().find("/nonexistent/calib"), std::string::npos) << s.status();
}

}  // namespace
}  // namespace lessmap::testing
