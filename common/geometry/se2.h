// SE(2) rigid transforms on the ground plane (x, y, yaw). Name instances by their frames:
// `world_from_body * point_in_body` gives the point in the world frame. Units: metres, radians.
#pragma once

#include <cmath>

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace lessmap {

// Wraps an angle to (-pi, pi].
inline double NormalizeAngle(double a) {
  a = std::fmod(a + M_PI, 2.0 * M_PI);
  if (a <= 0.0) a += 2.0 * M_PI;
  return a - M_PI;
}

class SE2 {
 public:
  SE2() = default;
  SE2(double x, double y, double yaw) : t_(x, y), yaw_(NormalizeAngle(yaw)) {}
  SE2(const Eigen::Vector2d& t, double yaw) : t_(t), yaw_(NormalizeAngle(yaw)) {}

  static SE2 Identity() { return SE2(); }

  const Eigen::Vector2d& translation() const { return t_; }
  double x() const { return t_.x(); }
  double y() const { return t_.y(); }
  double yaw() const { return yaw_; }

  Eigen::Matrix2d rotation() const {
    const double c = std::cos(yaw_), s = std::sin(yaw_);
    Eigen::Matrix2d r;
    r << c, -s, s, c;
    return r;
  }

  SE2 inverse() const {
    const Eigen::Matrix2d rt = rotation().transpose();
    return SE2(-(rt * t_), -yaw_);
  }

  SE2 operator*(const SE2& o) const { return SE2(t_ + rotation() * o.t_, yaw_ + o.yaw_); }
  Eigen::Vector2d operator*(const Eigen::Vector2d& p) const { return rotation() * p + t_; }
  // Rotates a direction (normal, tangent) without translating it.
  Eigen::Vector2d Rotate(const Eigen::Vector2d& v) const { return rotation() * v; }

  // The 3D isometry of this planar pose (z = 0, rotation about z).
  Eigen::Isometry3d ToIsometry3() const {
    Eigen::Isometry3d iso = Eigen::Isometry3d::Identity();
    iso.linear() = Eigen::AngleAxisd(yaw_, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    iso.translation() << t_.x(), t_.y(), 0.0;
    return iso;
  }
  // Projects a 3D isometry to the plane (keeps x, y and the yaw of the x axis).
  static SE2 FromIsometry3(const Eigen::Isometry3d& iso) {
    const Eigen::Vector3d xaxis = iso.linear().col(0);
    return SE2(iso.translation().x(), iso.translation().y(), std::atan2(xaxis.y(), xaxis.x()));
  }

  Eigen::Vector3d ToVector() const { return Eigen::Vector3d(t_.x(), t_.y(), yaw_); }
  static SE2 FromVector(const Eigen::Vector3d& v) { return SE2(v.x(), v.y(), v.z()); }

 private:
  Eigen::Vector2d t_ = Eigen::Vector2d::Zero();
  double yaw_ = 0.0;
};

}  // namespace lessmap
