// The types and small helpers every header of the engine shares.
//
// The engine's algorithms are plain C++ on Pinocchio's and coal's headers:
// nothing under include/lkm includes Python, boost.python or eigenpy, and
// their interfaces take and return Eigen, Pinocchio and standard types
// (bindings/ is the Python face).
//
// Conventions: every joint-indexed vector is in loop order (joints A, B, C,
// ...), angles in radians; the engine converts to Pinocchio's configuration
// (cos/sin pairs for continuous joints) itself. Twists and loop-Jacobian
// columns are in the paper's (w; v) order, in the fixed frame; Pinocchio's
// error and constraint Jacobian are in its (v; w) order.

#pragma once

#include <pinocchio/fwd.hpp>

#include <cmath>

#include <Eigen/Core>
#include <Eigen/SVD>

namespace lkm {

typedef Eigen::Matrix<double, 6, 1> Vec6;
typedef Eigen::Matrix<double, 6, 6> Mat6;
typedef Eigen::Matrix<double, 6, Eigen::Dynamic> Mat6x;
typedef Eigen::VectorXd VecX;
typedef Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> RowMatX;

// sigma_min / sigma_max of a 6 x 6 matrix (0 for the zero matrix).
inline double sigma_ratio(const Mat6& m) {
  Eigen::JacobiSVD<Mat6> svd(m);
  const Vec6 s = svd.singularValues();
  return s[0] > 0.0 ? s[5] / s[0] : 0.0;
}

inline double sign_of(double x) { return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0); }

// The angle in (-pi, pi] of the same pose, with sin and cos's exact argument
// reduction (fmod by the double 2 pi drifts from it beyond about 1e12 rad).
inline double wrap(double angle) {
  double s, c;
  ::sincos(angle, &s, &c);
  return std::atan2(s, c);
}

// The same in [-pi, pi).
inline double wrap_below(double angle) {
  const double w = wrap(angle);
  return w == M_PI ? -M_PI : w;
}

}  // namespace lkm
