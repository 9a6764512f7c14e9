#include "common/eval/calibration_eval.h"

#include <cmath>

#include <Eigen/Cholesky>

namespace lessmap {

GroundProjectionError GroundProjection(const Eigen::Isometry3d& gt, const Eigen::Isometry3d& est) {
  const Eigen::Vector3d foot(gt.translation().x(), gt.translation().y(), 0.0);
  const Eigen::Vector3d axis = gt.linear().col(2);
  const double heading = std::atan2(axis.y(), axis.x());
  double sum = 0.0;
  int n = 0;
  Eigen::Matrix3d xtx = Eigen::Matrix3d::Zero();
  Eigen::Matrix<double, 3, 2> xtq = Eigen::Matrix<double, 3, 2>::Zero();
  for (double range = 1.5; range <= 4.0 + 1e-9; range += 0.25) {
    for (double a = -M_PI / 3; a <= M_PI / 3 + 1e-9; a += M_PI / 36) {
      const Eigen::Vector3d p = foot + range * Eigen::Vector3d(std::cos(heading + a), std::sin(heading + a), 0.0);
      const Eigen::Vector3d dir = est.linear() * (gt.linear().transpose() * (p - gt.translation()));
      if (dir.z() >= -1e-6) continue;
      const Eigen::Vector3d q = est.translation() - est.translation().z() / dir.z() * dir;
      sum += (q - p).squaredNorm();
      ++n;
      const Eigen::Vector3d x(p.x(), p.y(), 1.0);
      xtx += x * x.transpose();
      xtq += x * q.head<2>().transpose();
    }
  }
  GroundProjectionError e;
  e.points = n;
  if (n < 3) return e;
  e.rms_m = std::sqrt(sum / n);
  const Eigen::Matrix<double, 3, 2> m = xtx.ldlt().solve(xtq);  // q = m^T (p, 1)
  e.scale_x = m(0, 0) - 1.0;
  e.scale_y = m(1, 1) - 1.0;
  return e;
}

}  // namespace lessmap
