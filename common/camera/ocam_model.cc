#include "common/camera/ocam_model.h"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <sstream>

#include <Eigen/Dense>

#include "absl/strings/str_cat.h"

namespace lessmap {
namespace {

bool AllFinite(const std::vector<double>& v) {
  for (double x : v)
    if (!std::isfinite(x)) return false;
  return true;
}

double Horner(const std::vector<double>& p, double x) {
  double r = 0.0;
  for (auto it = p.rbegin(); it != p.rend(); ++it) r = r * x + *it;
  return r;
}

}  // namespace

OCamModel::OCamModel(std::vector<double> poly, std::vector<double> inv_poly, double center_row,
                     double center_col, double c, double d, double e, int width, int height)
    : poly_(std::move(poly)), inv_poly_(std::move(inv_poly)), xc_(center_row), yc_(center_col),
      c_(c), d_(d), e_(e), width_(width), height_(height) {
  UpdateLimits();
}

double OCamModel::EvalPoly(double rho) const { return Horner(poly_, rho); }

void OCamModel::UpdateLimits() {
  max_rho_ = 0.0;
  const double corners[4][2] = {{0, 0}, {0, width_ - 1.0}, {height_ - 1.0, 0},
                                {height_ - 1.0, width_ - 1.0}};
  const double det = c_ - d_ * e_;
  for (const auto& rc : corners) {
    if (det == 0.0) break;
    const double xp = ((rc[0] - xc_) - d_ * (rc[1] - yc_)) / det;
    const double yp = (-e_ * (rc[0] - xc_) + c_ * (rc[1] - yc_)) / det;
    max_rho_ = std::max(max_rho_, std::hypot(xp, yp));
  }
  if (poly_.empty() || max_rho_ <= 0.0) return;
  min_theta_ = std::atan2(EvalPoly(max_rho_), max_rho_);
  // OCam theta is the elevation above the sensor plane, negative towards the optical axis.
  max_angle_from_axis_ = M_PI / 2.0 + min_theta_;
}

Eigen::Vector3d OCamModel::PixelToRay(const Eigen::Vector2d& uv) const {
  const double row = uv.y(), col = uv.x();
  const double invdet = 1.0 / (c_ - d_ * e_);
  const double xp = invdet * ((row - xc_) - d_ * (col - yc_));
  const double yp = invdet * (-e_ * (row - xc_) + c_ * (col - yc_));
  const double zp = EvalPoly(std::hypot(xp, yp));
  // OCam (row axis, column axis, -forward) -> camera frame (right, down, forward).
  return Eigen::Vector3d(yp, xp, -zp).normalized();
}

bool OCamModel::RayToPixel(const Eigen::Vector3d& ray, Eigen::Vector2d* uv) const {
  const double x = ray.y(), y = ray.x(), z = -ray.z();  // camera frame -> OCam
  const double norm = std::hypot(x, y);
  if (norm < 1e-12) {
    if (z > 0.0) return false;  // straight backwards
    *uv = Eigen::Vector2d(yc_, xc_);
    return true;
  }
  const double theta = std::atan(z / norm);
  if (theta > min_theta_ + 1e-9) return false;  // more oblique than the image corners
  const double rho = Horner(inv_poly_, theta);
  const double xx = x / norm * rho, yy = y / norm * rho;
  const double row = xx * c_ + yy * d_ + xc_;
  const double col = xx * e_ + yy + yc_;
  *uv = Eigen::Vector2d(col, row);
  return true;
}

absl::Status OCamModel::FitInversePolynomial(double max_error_px, int max_degree) {
  if (poly_.empty() || width_ <= 0 || height_ <= 0)
    return absl::FailedPreconditionError("OCam model: direct polynomial or size missing");
  UpdateLimits();
  const int n = 400;
  std::vector<double> thetas, rhos;
  for (int i = 1; i <= n; ++i) {
    const double rho = max_rho_ * 1.02 * i / n;
    thetas.push_back(std::atan2(EvalPoly(rho), rho));
    rhos.push_back(rho);
  }
  for (int degree = 4; degree <= max_degree; ++degree) {
    Eigen::MatrixXd a(n, degree + 1);
    Eigen::VectorXd b(n);
    for (int i = 0; i < n; ++i) {
      double p = 1.0;
      for (int j = 0; j <= degree; ++j) {
        a(i, j) = p;
        p *= thetas[i];
      }
      b(i) = rhos[i];
    }
    const Eigen::VectorXd coef = a.colPivHouseholderQr().solve(b);
    const double err = (a * coef - b).cwiseAbs().maxCoeff();
    if (err <= max_error_px || degree == max_degree) {
      inv_poly_.assign(coef.data(), coef.data() + coef.size());
      if (err > max_error_px)
        return absl::InternalError(
            absl::StrCat("OCam inverse polynomial fit error ", err, " px exceeds ", max_error_px));
      return absl::OkStatus();
    }
  }
  return absl::InternalError("unreachable");
}

absl::Status OCamModel::Validate() const {
  if (width_ <= 0 || height_ <= 0)
    return absl::InvalidArgumentError(
        absl::StrCat("OCam model: image size must be positive, got ", width_, "x", height_));
  if (poly_.size() < 2 || inv_poly_.empty())
    return absl::InvalidArgumentError("OCam model: direct or inverse polynomial is empty");
  if (!AllFinite(poly_) || !AllFinite(inv_poly_) || !std::isfinite(xc_) || !std::isfinite(yc_) ||
      !std::isfinite(c_) || !std::isfinite(d_) || !std::isfinite(e_))
    return absl::InvalidArgumentError("OCam model: non-finite coefficient");
  if (poly_[1] != 0.0)
    return absl::InvalidArgumentError("OCam model: a1 of the direct polynomial must be 0");
  if (poly_[0] >= 0.0)
    return absl::InvalidArgumentError("OCam model: a0 must be negative (forward rays have z < 0)");
  if (std::abs(c_ - d_ * e_) < 1e-9)
    return absl::InvalidArgumentError("OCam model: affine matrix [c d; e 1] is singular");
  // theta(rho) must increase strictly over the image, or pixels would share rays.
  double prev = -M_PI;
  for (int i = 1; i <= 200; ++i) {
    const double rho = max_rho_ * i / 200.0;
    const double theta = std::atan2(EvalPoly(rho), rho);
    if (theta <= prev)
      return absl::InvalidArgumentError(
          absl::StrCat("OCam model: direct polynomial not monotonic at rho = ", rho, " px"));
    prev = theta;
  }
  return absl::OkStatus();
}

absl::StatusOr<OCamModel> MakeFisheyeModel(int width, int height, double fov_rad, double k2,
                                           Eigen::Vector2d center_offset_px) {
  if (width <= 0 || height <= 0 || !(fov_rad > 0.5) || !(fov_rad < 2.0 * M_PI * 0.6))
    return absl::InvalidArgumentError("fisheye: bad size or field of view");
  const double circle = 0.5 * width;  // image circle radius fits the width
  const double half = 0.5 * fov_rad;
  const double f = circle / (half + k2 * half * half * half);
  const double xc = 0.5 * (height - 1) + center_offset_px.y();
  const double yc = 0.5 * (width - 1) + center_offset_px.x();
  const double rho_max = 1.03 * std::hypot(0.5 * width, 0.5 * height);
  // Angle from the axis as a function of rho: invert r = f (a + k2 a^3) by Newton.
  auto angle_of = [&](double rho) {
    double a = rho / f;
    for (int it = 0; it < 30; ++it) {
      const double g = f * (a + k2 * a * a * a) - rho;
      a -= g / (f * (1.0 + 3.0 * k2 * a * a));
    }
    return a;
  };
  // Fit z(rho) = a0 + a2 rho^2 + a3 rho^3 + a4 rho^4 to z = -rho / tan(angle(rho)),
  // weighted so the result is exact where most pixels are.
  const int n = 300;
  Eigen::MatrixXd a(n, 4);
  Eigen::VectorXd b(n);
  for (int i = 0; i < n; ++i) {
    const double rho = rho_max * (i + 0.5) / n;
    const double ang = angle_of(rho);
    const double z = -rho * std::cos(ang) / std::max(std::sin(ang), 1e-9);
    a(i, 0) = 1.0;
    a(i, 1) = rho * rho;
    a(i, 2) = rho * rho * rho;
    a(i, 3) = rho * rho * rho * rho;
    b(i) = z;
  }
  // Scale columns for conditioning.
  Eigen::Vector4d scale(1.0, rho_max * rho_max, std::pow(rho_max, 3), std::pow(rho_max, 4));
  for (int j = 0; j < 4; ++j) a.col(j) /= scale(j);
  Eigen::Vector4d coef = a.colPivHouseholderQr().solve(b);
  coef = coef.cwiseQuotient(scale);
  OCamModel model({coef(0), 0.0, coef(1), coef(2), coef(3)}, {}, xc, yc, 1.0, 0.0, 0.0, width,
                  height);
  absl::Status st = model.FitInversePolynomial();
  if (!st.ok()) return st;
  st = model.Validate();
  if (!st.ok()) return st;
  return model;
}

// calib_results.txt as written by OCamCalib's Matlab toolbox: comment lines start with '#',
// then: direct polynomial (count, coefficients), inverse polynomial (count, coefficients),
// centre (row, column), affine (c, d, e), image size (height, width).
absl::StatusOr<OCamModel> ReadOCamCalib(const std::string& path) {
  std::ifstream in(path);
  if (!in) return absl::NotFoundError(absl::StrCat("cannot open calibration file ", path));
  std::string line, data;
  while (std::getline(in, line)) {
    const auto first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    data += line + " ";
  }
  std::istringstream ss(data);
  auto fail = [&](const char* what) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": malformed OCamCalib file (", what, ")"));
  };
  auto read_poly = [&](std::vector<double>* p) -> bool {
    int count = 0;
    if (!(ss >> count) || count < 1 || count > 64) return false;
    p->resize(count);
    for (double& v : *p)
      if (!(ss >> v)) return false;
    return true;
  };
  std::vector<double> poly, inv;
  double xc, yc, c, d, e;
  int h, w;
  if (!read_poly(&poly)) return fail("direct polynomial");
  if (!read_poly(&inv)) return fail("inverse polynomial");
  if (!(ss >> xc >> yc)) return fail("centre");
  if (!(ss >> c >> d >> e)) return fail("affine parameters");
  if (!(ss >> h >> w)) return fail("image size");
  std::string extra;
  if (ss >> extra) return fail("trailing data");
  OCamModel model(poly, inv, xc, yc, c, d, e, w, h);
  absl::Status st = model.Validate();
  if (!st.ok()) return absl::InvalidArgumentError(absl::StrCat(path, ": ", st.message()));
  return model;
}

absl::Status WriteOCamCalib(const OCamModel& m, const std::string& path) {
  std::ofstream out(path);
  if (!out) return absl::PermissionDeniedError(absl::StrCat("cannot write ", path));
  out << std::setprecision(17);
  out << "#polynomial coefficients for the DIRECT mapping function (ocam_model.ss in MATLAB)."
         " These are used by cam2world\n\n";
  out << m.poly().size();
  for (double v : m.poly()) out << " " << v;
  out << "\n\n#polynomial coefficients for the inverse mapping function (ocam_model.invpol in"
         " MATLAB). These are used by world2cam\n\n";
  out << m.inv_poly().size();
  for (double v : m.inv_poly()) out << " " << v;
  out << "\n\n#center: \"row\" and \"column\", starting from 0 (C convention)\n\n";
  out << m.center_row() << " " << m.center_col() << "\n\n";
  out << "#affine parameters \"c\", \"d\", \"e\"\n\n";
  out << m.c() << " " << m.d() << " " << m.e() << "\n\n";
  out << "#image size: \"height\" and \"width\"\n\n" << m.height() << " " << m.width() << "\n";
  out.close();
  if (!out) return absl::DataLossError(absl::StrCat("failed writing ", path));
  return absl::OkStatus();
}

}  // namespace lessmap
