// One scalar measurement update of a linear Kalman filter, shared by the filters of the
// vehicle (attitude, wheel scale).
#pragma once

#include <Eigen/Core>

namespace lessmap {

// x += K r, P -= K h^T P for the measurement z = h^T x + noise of `variance`, `residual` =
// z - h^T x. A non-positive innovation variance leaves the state as it is.
template <int N>
void KalmanUpdate(const Eigen::Matrix<double, N, 1>& h, double residual, double variance,
                  Eigen::Matrix<double, N, 1>* x, Eigen::Matrix<double, N, N>* p) {
  const Eigen::Matrix<double, N, 1> ph = *p * h;
  const double s = h.dot(ph) + variance;
  if (!(s > 0.0)) return;
  const Eigen::Matrix<double, N, 1> k = ph / s;
  *x += k * residual;
  *p -= k * ph.transpose();
  *p = 0.5 * (*p + p->transpose());
}

}  // namespace lessmap
