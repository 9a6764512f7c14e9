#include "server/service/convert.h"

#include <cmath>

#include <Eigen/Cholesky>

#include "absl/strings/str_cat.h"

namespace lessmap::server {

void LineToProto(const MapLine& l, v1::Line* p) {
  p->set_id(l.id);
  p->set_x0(l.p0.x());
  p->set_y0(l.p0.y());
  p->set_x1(l.p1.x());
  p->set_y1(l.p1.y());
  p->set_nx(l.normal.x());
  p->set_ny(l.normal.y());
  p->set_line_class(l.label == Label::kYellowPaint ? v1::LINE_CLASS_YELLOW : v1::LINE_CLASS_WHITE);
  p->set_log_odds(l.log_odds);
  p->set_observations(l.observations);
  p->set_tentative(l.tentative);
}

absl::Status ValidateName(const std::string& v, const char* field, const ServerLimits& limits) {
  if (v.empty()) return absl::InvalidArgumentError(absl::StrCat(field, " is empty"));
  if (static_cast<int>(v.size()) > limits.max_string_bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, " is longer than ", limits.max_string_bytes, " bytes"));
  }
  for (unsigned char c : v) {
    if (c < 0x21 || c > 0x7e) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, " must be printable ASCII without spaces"));
    }
  }
  return absl::OkStatus();
}

namespace {

absl::Status CheckCoord(double v, double bound, const std::string& field) {
  if (!std::isfinite(v)) return absl::InvalidArgumentError(absl::StrCat(field, " is not finite"));
  if (std::abs(v) > bound) {
    return absl::InvalidArgumentError(absl::StrCat(field, " = ", v, " is out of bounds (|v| <= ",
                                                   bound, " m)"));
  }
  return absl::OkStatus();
}

#define LESSMAP_CHECK(expr)            \
  do {                                 \
    absl::Status _s = (expr);          \
    if (!_s.ok()) return _s;           \
  } while (0)

}  // namespace

absl::StatusOr<std::vector<MapKeyframe>> KeyframesFromProto(const v1::UploadKeyframesRequest& r,
                                                            const ServerLimits& limits) {
  LESSMAP_CHECK(ValidateName(r.upload_id(), "upload_id", limits));
  LESSMAP_CHECK(ValidateName(r.vehicle_id(), "vehicle_id", limits));
  LESSMAP_CHECK(ValidateName(r.site(), "site", limits));
  if (r.keyframes_size() == 0) return absl::InvalidArgumentError("keyframes is empty");
  if (r.keyframes_size() > limits.max_keyframes_per_upload) {
    return absl::ResourceExhaustedError(absl::StrCat("keyframes: ", r.keyframes_size(),
                                                     " > limit ", limits.max_keyframes_per_upload));
  }
  const double bound = limits.max_coordinate_m;
  std::vector<MapKeyframe> out;
  out.reserve(r.keyframes_size());
  for (int k = 0; k < r.keyframes_size(); ++k) {
    const v1::Keyframe& p = r.keyframes(k);
    const std::string f = absl::StrCat("keyframes[", k, "]");
    MapKeyframe kf;
    kf.id = p.id();
    kf.timestamp_ns = p.timestamp_ns();
    LESSMAP_CHECK(CheckCoord(p.x(), bound, f + ".x"));
    LESSMAP_CHECK(CheckCoord(p.y(), bound, f + ".y"));
    LESSMAP_CHECK(CheckCoord(p.yaw(), 100.0, f + ".yaw"));
    kf.world_from_keyframe = SE2(p.x(), p.y(), p.yaw());
    if (p.covariance_size() != 0 && p.covariance_size() != 9) {
      return absl::InvalidArgumentError(absl::StrCat(f, ".covariance must have 0 or 9 entries, has ",
                                                     p.covariance_size()));
    }
    for (int i = 0; i < p.covariance_size(); ++i) {
      if (!std::isfinite(p.covariance(i))) {
        return absl::InvalidArgumentError(absl::StrCat(f, ".covariance[", i, "] is not finite"));
      }
      kf.covariance(i / 3, i % 3) = p.covariance(i);
    }
    if (p.covariance_size() == 9) {
      const Eigen::Matrix3d& c = kf.covariance;
      if (!c.isApprox(c.transpose(), 1e-6) || c.llt().info() != Eigen::Success) {
        return absl::InvalidArgumentError(absl::StrCat(f, ".covariance must be symmetric positive definite"));
      }
    }
    kf.valid = p.valid();
    if (p.lines_size() > limits.max_lines_per_keyframe) {
      return absl::ResourceExhaustedError(absl::StrCat(f, ".lines: ", p.lines_size(), " > limit ",
                                                       limits.max_lines_per_keyframe));
    }
    for (int i = 0; i < p.lines_size(); ++i) {
      const v1::Line& l = p.lines(i);
      const std::string lf = absl::StrCat(f, ".lines[", i, "]");
      LESSMAP_CHECK(CheckCoord(l.x0(), bound, lf + ".x0"));
      LESSMAP_CHECK(CheckCoord(l.y0(), bound, lf + ".y0"));
      LESSMAP_CHECK(CheckCoord(l.x1(), bound, lf + ".x1"));
      LESSMAP_CHECK(CheckCoord(l.y1(), bound, lf + ".y1"));
      LESSMAP_CHECK(CheckCoord(l.nx(), 1.01, lf + ".nx"));
      LESSMAP_CHECK(CheckCoord(l.ny(), 1.01, lf + ".ny"));
      LESSMAP_CHECK(CheckCoord(l.log_odds(), 1e6, lf + ".log_odds"));
      const Eigen::Vector2d n(l.nx(), l.ny());
      if (std::abs(n.norm() - 1.0) > 0.01) {
        return absl::InvalidArgumentError(absl::StrCat(lf, ".normal is not a unit vector"));
      }
      if (l.line_class() != v1::LINE_CLASS_WHITE && l.line_class() != v1::LINE_CLASS_YELLOW) {
        return absl::InvalidArgumentError(absl::StrCat(lf, ".line_class must be WHITE or YELLOW"));
      }
      if (l.observations() < 0) {
        return absl::InvalidArgumentError(absl::StrCat(lf, ".observations is negative"));
      }
      KeyframeLine kl;
      kl.line.p0 = {l.x0(), l.y0()};
      kl.line.p1 = {l.x1(), l.y1()};
      kl.line.normal = n;
      kl.line.label = static_cast<Label>(l.line_class());
      kl.log_odds = l.log_odds();
      kl.observations = l.observations();
      kf.lines.push_back(kl);
    }
    if (p.has_observed()) {
      const v1::ObservedMask& m = p.observed();
      const std::string mf = f + ".observed";
      LESSMAP_CHECK(CheckCoord(m.origin_x(), bound, mf + ".origin_x"));
      LESSMAP_CHECK(CheckCoord(m.origin_y(), bound, mf + ".origin_y"));
      if (!std::isfinite(m.cell_size_m()) || m.cell_size_m() < 0.05 || m.cell_size_m() > 10.0) {
        return absl::InvalidArgumentError(absl::StrCat(mf, ".cell_size_m must be in [0.05, 10]"));
      }
      const uint64_t cells = uint64_t{m.width()} * m.height();
      if (cells > static_cast<uint64_t>(limits.max_mask_cells)) {
        return absl::ResourceExhaustedError(absl::StrCat(mf, ": ", cells, " cells > limit ",
                                                         limits.max_mask_cells));
      }
      if (m.bits().size() != (cells + 7) / 8) {
        return absl::InvalidArgumentError(absl::StrCat(mf, ".bits has ", m.bits().size(),
                                                       " bytes, width*height needs ",
                                                       (cells + 7) / 8));
      }
      kf.observed.origin = {m.origin_x(), m.origin_y()};
      kf.observed.cell_size_m = m.cell_size_m();
      kf.observed.width = static_cast<int32_t>(m.width());
      kf.observed.height = static_cast<int32_t>(m.height());
      kf.observed.bits.assign(m.bits().begin(), m.bits().end());
      LESSMAP_CHECK(CheckCoord(kf.observed.Max().x(), bound, mf + " extent x"));
      LESSMAP_CHECK(CheckCoord(kf.observed.Max().y(), bound, mf + " extent y"));
    }
    out.push_back(std::move(kf));
  }
  return out;
}

}  // namespace lessmap::server
