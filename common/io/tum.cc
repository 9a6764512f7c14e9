#include "common/io/tum.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"

namespace lessmap {

absl::StatusOr<std::vector<StampedPose>> ReadTum(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open trajectory ", path));
  std::vector<StampedPose> poses;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream ss(line);
    std::string t_str;
    double v[7];
    ss >> t_str;
    for (double& x : v) ss >> x;
    if (!ss || t_str.empty())
      return absl::InvalidArgumentError(absl::StrCat(path, ":", line_no, ": expected 8 numbers"));
    // Parse seconds exactly to nanoseconds (no double rounding of large stamps).
    int64_t sec = 0, frac_ns = 0;
    const auto dot = t_str.find('.');
    try {
      sec = std::stoll(t_str.substr(0, dot));
      if (dot != std::string::npos) {
        std::string frac = t_str.substr(dot + 1, 9);
        while (frac.size() < 9) frac += '0';
        frac_ns = std::stoll(frac);
      }
    } catch (...) {
      return absl::InvalidArgumentError(absl::StrCat(path, ":", line_no, ": bad timestamp"));
    }
    bool finite = true;
    for (double x : v) finite = finite && std::isfinite(x);
    Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
    if (!finite || std::abs(q.norm() - 1.0) > 1e-3)
      return absl::InvalidArgumentError(
          absl::StrCat(path, ":", line_no, ": non-finite value or non-unit quaternion"));
    StampedPose p;
    p.timestamp_ns = sec * 1000000000LL + (sec < 0 ? -frac_ns : frac_ns);
    p.world_from_body.linear() = q.normalized().toRotationMatrix();
    p.world_from_body.translation() << v[0], v[1], v[2];
    poses.push_back(p);
  }
  return poses;
}

absl::Status WriteTum(const std::vector<StampedPose>& poses, const std::string& path) {
  std::ofstream out(path);
  if (!out) return absl::PermissionDeniedError(absl::StrCat("cannot write ", path));
  out << "# timestamp tx ty tz qx qy qz qw (world_from_body)\n";
  char buf[256];
  for (const auto& p : poses) {
    const Eigen::Quaterniond q(p.world_from_body.linear());
    const Eigen::Vector3d& t = p.world_from_body.translation();
    std::snprintf(buf, sizeof(buf), "%lld.%09lld %.6f %.6f %.6f %.9f %.9f %.9f %.9f\n",
                  static_cast<long long>(p.timestamp_ns / 1000000000LL),
                  static_cast<long long>(p.timestamp_ns % 1000000000LL), t.x(), t.y(), t.z(), q.x(),
                  q.y(), q.z(), q.w());
    out << buf;
  }
  out.close();
  if (!out) return absl::DataLossError(absl::StrCat("failed writing ", path));
  return absl::OkStatus();
}

const StampedPose* NearestPose(const std::vector<StampedPose>& poses, int64_t t, int64_t max_gap_ns) {
  auto it = std::lower_bound(poses.begin(), poses.end(), t,
                             [](const StampedPose& p, int64_t v) { return p.timestamp_ns < v; });
  const StampedPose* best = it != poses.end() ? &*it : nullptr;
  if (it != poses.begin() &&
      (!best || std::llabs(std::prev(it)->timestamp_ns - t) < std::llabs(best->timestamp_ns - t)))
    best = &*std::prev(it);
  return best != nullptr && std::llabs(best->timestamp_ns - t) <= max_gap_ns ? best : nullptr;
}

}  // namespace lessmap
