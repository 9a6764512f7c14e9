// `lessmap extract DATASET --frame K --out DIR`: one frame through the front end.
#include <filesystem>
#include <iostream>

#include <opencv2/imgcodecs.hpp>

#include "absl/strings/str_cat.h"
#include "client_sdk/tools/commands.h"
#include "client_sdk/tools/frontend_flags.h"
#include "common/io/geojson.h"

namespace lessmap::tools {
namespace {

const char* LabelName(Label l) {
  switch (l) {
    case Label::kWhitePaint: return "white";
    case Label::kYellowPaint: return "yellow";
    default: return "other";
  }
}

std::vector<GeoFeature> LinesToGeo(const FrameFeatures& f, const SE2& frame_from_body) {
  std::vector<GeoFeature> out;
  for (const LineFeature& l : f.lines) {
    GeoFeature g;
    g.type = GeoFeature::Type::kLineString;
    g.rings.push_back({frame_from_body * l.p0, frame_from_body * l.p1});
    const Eigen::Vector2d n = frame_from_body.Rotate(l.normal);
    g.properties = {{"label", LabelName(l.label)}, {"confidence", l.confidence},
                    {"point_count", l.point_count}, {"fit_rms", l.fit_rms},
                    {"normal", {n.x(), n.y()}}, {"contour_id", l.contour_id}};
    out.push_back(std::move(g));
  }
  return out;
}

struct ExtractArgs {
  std::string dataset;
  size_t frame = 0;
  std::string out;
  FrontEndFlags fe;
};

absl::Status RunExtract(const ExtractArgs& a) {
  auto ds = Dataset::Open(a.dataset);
  if (!ds.ok()) return ds.status();
  if (a.frame >= ds->num_frames())
    return absl::OutOfRangeError(absl::StrCat("--frame ", a.frame, ": the data set has ",
                                              ds->num_frames(), " frames"));
  auto fe = MakeFrontEnd(*ds, a.fe);
  if (!fe.ok()) return fe.status();
  auto images = ds->LoadImages(a.frame);
  if (!images.ok()) return images.status();
  const int64_t t = ds->frame_timestamps()[a.frame];
  SensorCursor sensors(*ds);
  sensors.FeedUntil(t, *fe);  // the body attitude at the frame
  auto features = fe->Process(*images, t);
  if (!features.ok()) return features.status();
  std::error_code ec;
  std::filesystem::create_directories(a.out, ec);
  if (ec) return absl::PermissionDeniedError(absl::StrCat("cannot create ", a.out, ": ", ec.message()));
  const std::filesystem::path dir(a.out);
  absl::Status st = WriteGeoJson(LinesToGeo(*features, SE2::Identity()), (dir / "lines_body.geojson").string());
  if (!st.ok()) return st;
  auto pose = GroundTruthPose(*ds, t);
  if (pose.ok()) {
    st = WriteGeoJson(LinesToGeo(*features, pose->Planar()), (dir / "lines_world.geojson").string());
    if (!st.ok()) return st;
  } else {
    std::cerr << "note: " << pose.status().message() << "; lines_world.geojson not written\n";
  }
  const std::string overlay = (dir / "overlay.png").string();
  if (!cv::imwrite(overlay, DrawFrontEndOverlay(*fe, *features)))
    return absl::DataLossError(absl::StrCat("cannot write ", overlay));
  std::cout << "frame " << a.frame << " (t = " << t << " ns): " << features->lines.size()
            << " lines, " << features->points.size() << " contour points -> " << a.out << "\n";
  return absl::OkStatus();
}

}  // namespace

void RegisterExtractCommand(CLI::App& app) {
  auto args = std::make_shared<ExtractArgs>();
  CLI::App* cmd = app.add_subcommand(
      "extract",
      "Run the front end on one frame. Writes lines_body.geojson (body frame, metres), "
      "lines_world.geojson (the same lines moved by the recorded ground-truth pose: for "
      "viewing only, the front end never uses ground truth) and overlay.png (bird's-eye "
      "image with contour normals and lines).");
  cmd->add_option("DATASET", args->dataset, "data set directory")->required();
  cmd->add_option("--frame", args->frame, "frame index")->required();
  cmd->add_option("--out", args->out, "output directory")->required();
  AddFrontEndFlags(cmd, &args->fe);
  cmd->callback([args] {
    const absl::Status st = RunExtract(*args);
    if (!st.ok()) {
      std::cerr << "lessmap extract: " << st.message() << "\n";
      throw CLI::RuntimeError(kExitFailure);
    }
  });
}

}  // namespace lessmap::tools
