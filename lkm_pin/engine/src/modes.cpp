// The elimination of assembly modes (see lkm/modes.hpp).

#include "lkm/modes.hpp"

#include <algorithm>
#include <cmath>
#include <complex>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/QR>
#include <Eigen/SVD>

#include <pinocchio/spatial.hpp>

namespace lkm {
namespace modes {

namespace {

pinocchio::SE3 rz(double t) {
  const double c = std::cos(t), s = std::sin(t);
  Eigen::Matrix3d r;
  r << c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0;
  return pinocchio::SE3(r, Eigen::Vector3d::Zero());
}

Vec14 fourteen(const Eigen::Vector3d& l, const Eigen::Vector3d& p) {
  Vec14 f;
  const double pp = p.dot(p), pl = p.dot(l);
  f << l, p, pp, pl, p.cross(l), pp * l - 2.0 * pl * p;
  return f;
}

}  // namespace

Eliminator::Eliminator(const Eigen::Matrix<double, 6, Eigen::Dynamic>& screws, double scale,
                       const std::vector<int>& passive)
    : n_(int(screws.cols())), passive_(passive) {
  for (int i = 0; i < n_; ++i) {
    Eigen::Vector3d w = screws.col(i).head<3>();
    const double norm = w.norm();
    w /= norm;
    const Eigen::Vector3d v = screws.col(i).tail<3>() / (norm * scale);
    twists_.push_back(pinocchio::Motion(v, w));
    if (std::find(passive.begin(), passive.end(), i) != passive.end()) {
      const Eigen::Vector3d point = w.cross(v);
      Eigen::Vector3d a = std::abs(w.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
      Eigen::Vector3d x = (a - w * a.dot(w)).normalized();
      Eigen::Matrix3d r;
      r.col(0) = x;
      r.col(1) = w.cross(x);
      r.col(2) = w;
      frames_.push_back(pinocchio::SE3(r, point));
    }
  }
  const double t[3] = {0.0, 2.0 * M_PI / 3.0, 4.0 * M_PI / 3.0};
  Eigen::Matrix3d g;
  for (int a = 0; a < 3; ++a) g.row(a) << std::cos(t[a]), std::sin(t[a]), 1.0;
  grid_inverse_ = g.inverse();
  for (int a = 0; a < 3; ++a) grid_[a] = t[a];
}

Elimination Eliminator::run(const Eigen::VectorXd& q, int attempt) const {
  Elimination out;
  out.first = attempt % 6;
  const bool reversed = (attempt / 6) % 2 == 1;
  out.reversed = reversed;
  // Role r (0-based) is passive joint order[r]; backwards, each joint turns
  // by exp(-xi t), a turn by t about the flipped axis (frame F Rx(pi)).
  int order[6];
  for (int r = 0; r < 6; ++r) order[r] = reversed ? (6 + out.first - r) % 6 : (out.first + r) % 6;
  const pinocchio::SE3 flip(Eigen::Vector3d(1.0, -1.0, -1.0).asDiagonal().toDenseMatrix(),
                            Eigen::Vector3d::Zero());
  pinocchio::SE3 c[6];
  for (int r = 0; r < 6; ++r) {
    const int k = order[r], next = order[(r + 1) % 6];
    pinocchio::SE3 a = pinocchio::SE3::Identity();
    if (!reversed) {
      for (int m = (passive_[k] + 1) % n_; m != passive_[next]; m = (m + 1) % n_)
        a = a * pinocchio::exp6(twists_[m] * q[m]);
    } else {
      for (int m = (passive_[k] + n_ - 1) % n_; m != passive_[next]; m = (m + n_ - 1) % n_)
        a = a * pinocchio::exp6(twists_[m] * (-q[m]));
    }
    const pinocchio::SE3 fk = reversed ? frames_[k] * flip : frames_[k];
    const pinocchio::SE3 fn = reversed ? frames_[next] * flip : frames_[next];
    c[r] = fk.actInv(a * fn);
  }
  const pinocchio::SE3 c2i = c[1].inverse(), c1i = c[0].inverse(), c6i = c[5].inverse();
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ();

  // Left side: coefficients of g_i(t3) g_j(t4) g_k(t5), column 9 i + 3 j + k.
  Eigen::Matrix<double, 14, 27> samples, left;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b)
      for (int d = 0; d < 3; ++d) {
        const pinocchio::SE3 m = rz(grid_[a]) * c[2] * rz(grid_[b]) * c[3] * rz(grid_[d]) * c[4];
        samples.col(9 * a + 3 * b + d) = fourteen(m.rotation() * z, m.translation());
      }
  left.setZero();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k)
        for (int a = 0; a < 3; ++a)
          for (int b = 0; b < 3; ++b)
            for (int d = 0; d < 3; ++d)
              left.col(9 * i + 3 * j + k) += grid_inverse_(i, a) * grid_inverse_(j, b) *
                                             grid_inverse_(k, d) * samples.col(9 * a + 3 * b + d);
  // Right side: coefficients of g_i(t1) g_j(t2), column 3 i + j (8 is the constant).
  Eigen::Matrix<double, 14, 9> rsamples, right;
  for (int a = 0; a < 3; ++a)
    for (int b = 0; b < 3; ++b) {
      const pinocchio::SE3 m = c2i * rz(-grid_[b]) * c1i * rz(-grid_[a]) * c6i;
      rsamples.col(3 * a + b) = fourteen(m.rotation() * z, m.translation());
    }
  right.setZero();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int a = 0; a < 3; ++a)
        for (int b = 0; b < 3; ++b)
          right.col(3 * i + j) += grid_inverse_(i, a) * grid_inverse_(j, b) * rsamples.col(3 * a + b);
  const Eigen::Matrix<double, 14, 8> h8 = right.leftCols<8>();
  // The one decomposition of a dynamic-size matrix: it runs once per
  // elimination, and Eigen's fixed 14 x 8 SVD costs about 50 s and 0.9 GB to compile.
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(Eigen::MatrixXd(h8), Eigen::ComputeFullU | Eigen::ComputeFullV);
  const auto& sv = svd.singularValues();
  if (!(sv[7] > kRank * sv[0])) {
    out.problem = "the right-hand side of the elimination is rank deficient";
    return out;
  }
  const Eigen::Matrix<double, 6, 14> null = svd.matrixU().rightCols<6>().transpose();
  Eigen::Matrix<double, 6, 27> s = null * left;
  s.col(26) -= null * right.col(8);

  // Offsets d3, d4, d5 (t = phi + d), fixed per attempt.
  double d[3];
  for (int k = 0; k < 3; ++k) {
    const double golden[3] = {0.6180339887498949, 0.4142135623730951, 0.7320508075688772};
    const double f = std::fmod(0.2718281828 + (attempt + 1) * golden[k], 1.0);
    d[k] = (2.0 * f - 1.0) * M_PI;
  }
  // g(phi + d) in terms of g(phi): cos -> (c, -s_d ...). Rotate the cos/sin
  // coefficient pairs of each variable.
  for (int axis = 0; axis < 3; ++axis) {
    const double cd = std::cos(d[axis]), sd = std::sin(d[axis]);
    const int stride = axis == 0 ? 9 : (axis == 1 ? 3 : 1);
    for (int col = 0; col < 27; ++col) {
      if ((col / stride) % 3 != 0) continue;
      const Eigen::Matrix<double, 6, 1> sc = s.col(col), ss = s.col(col + stride);
      s.col(col) = sc * cd + ss * sd;
      s.col(col + stride) = -sc * sd + ss * cd;
    }
  }
  // Half-angle tangents: (1 + x^2) g = (1 - x^2, 2 x, 1 + x^2) in powers (1, x, x^2).
  Eigen::Matrix3d w;
  w << 1.0, 0.0, -1.0, 0.0, 2.0, 0.0, 1.0, 0.0, 1.0;
  Mat12 m[3];
  for (int a = 0; a < 3; ++a) m[a].setZero();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) {
        const Eigen::Matrix<double, 6, 1> col = s.col(9 * i + 3 * j + k);
        for (int a = 0; a < 3; ++a)
          for (int b = 0; b < 3; ++b)
            for (int e = 0; e < 3; ++e) {
              const double f = w(i, a) * w(j, b) * w(k, e);
              if (f == 0.0) continue;
              m[a].block<6, 1>(0, 3 * b + e) += f * col;
              m[a].block<6, 1>(6, 3 * (b + 1) + e) += f * col;
            }
      }
  // Regular pencil: M at a fixed x3 invertible.
  {
    const double x = 0.3819660112501051;
    const Eigen::PartialPivLU<Mat12> check(m[0] + x * m[1] + x * x * m[2]);
    if (!(check.rcond() > kRank)) {
      out.problem = "the eliminated 12 x 12 system is singular for every t3";
      return out;
    }
  }
  // The eigenvalues x3 of the pencil: of the companion matrix when the
  // leading coefficient M2 is well conditioned (the usual case, a standard
  // eigenproblem), else by QZ on the 24 x 24 pencil (which also shows
  // eigenvalues at infinity).
  std::vector<std::complex<double>> values;
  int infinite = 0;
  const Eigen::PartialPivLU<Mat12> lead(m[2]);
  if (lead.rcond() > 1e-10) {
    Eigen::Matrix<double, 24, 24> companion = Eigen::Matrix<double, 24, 24>::Zero();
    companion.topRightCorner<12, 12>().setIdentity();
    companion.bottomLeftCorner<12, 12>() = -lead.solve(m[0]);
    companion.bottomRightCorner<12, 12>() = -lead.solve(m[1]);
    Eigen::EigenSolver<Eigen::Matrix<double, 24, 24>> es(companion, false);
    if (es.info() != Eigen::Success) {
      out.problem = "the eigenvalue solver did not converge";
      return out;
    }
    for (int k = 0; k < 24; ++k) values.push_back(es.eigenvalues()[k]);
  } else {
    Eigen::MatrixXd pa = Eigen::MatrixXd::Zero(24, 24), pb = Eigen::MatrixXd::Zero(24, 24);
    pa.topRightCorner(12, 12).setIdentity();
    pa.bottomLeftCorner(12, 12) = -m[0];
    pa.bottomRightCorner(12, 12) = -m[1];
    pb.topLeftCorner(12, 12).setIdentity();
    pb.bottomRightCorner(12, 12) = m[2];
    Eigen::GeneralizedEigenSolver<Eigen::MatrixXd> ges(pa, pb, false);
    if (ges.info() != Eigen::Success) {
      out.problem = "the generalized eigenvalue solver did not converge";
      return out;
    }
    for (int k = 0; k < 24; ++k) {
      const std::complex<double> alpha = ges.alphas()[k];
      const double beta = ges.betas()[k];
      if (!(std::abs(beta) * kInfinite > std::abs(alpha)))
        ++infinite;
      else
        values.push_back(alpha / beta);
    }
  }
  int spurious = 0;
  std::vector<double> real_x, real_imag;
  for (const std::complex<double>& x : values) {
    if (std::abs(x - std::complex<double>(0, 1)) < kSpuriousTolerance ||
        std::abs(x + std::complex<double>(0, 1)) < kSpuriousTolerance) {
      ++spurious;
      continue;
    }
    ++out.complex_count;
    // Im t3 = Im 2 atan(x) ~ 2 Im x / (1 + |x|^2) near the real axis.
    const double imag = 2.0 * std::abs(x.imag()) / (1.0 + std::norm(x));
    if (imag <= kRealTolerance) {
      real_x.push_back(x.real());
      real_imag.push_back(imag);
    }
  }
  if (infinite) {
    out.problem = std::to_string(infinite) + " eigenvalues at infinity (solutions at infinity)";
    return out;
  }
  // No angle gives x3 = +-i: eigenvalues there are never solutions. A general
  // chain has exactly 8; a special one more (and fewer complex solutions).
  if (spurious < 8) {
    out.problem = std::to_string(spurious) + " eigenvalues at +-i where at least 8 were expected";
    return out;
  }
  out.spurious = spurious;
  out.real_count = int(real_x.size());
  // Real eigenvalues closer than this are one x3 (a root shared by several
  // solutions, or a double root); each such cluster is solved once.
  std::vector<int> sorted(real_x.size());
  for (std::size_t r = 0; r < sorted.size(); ++r) sorted[r] = int(r);
  std::sort(sorted.begin(), sorted.end(), [&](int i, int j) { return real_x[i] < real_x[j]; });
  for (std::size_t start = 0; start < sorted.size();) {
    std::size_t end = start + 1;
    while (end < sorted.size() &&
           real_x[sorted[end]] - real_x[sorted[end - 1]] <= 1e-6 * (1.0 + std::abs(real_x[sorted[end]])))
      ++end;
    double x3 = 0.0, imag = 0.0;
    for (std::size_t r = start; r < end; ++r) {
      x3 += real_x[sorted[r]] / double(end - start);
      imag = std::max(imag, real_imag[sorted[r]]);
    }
    const int cluster = int(end - start);
    start = end;
    // The singular values and right singular vectors of M(x3), from the
    // symmetric eigenproblem of M^T M (ascending; five times cheaper than a
    // Jacobi SVD at this size, and accurate enough for a start that Newton polishes).
    const Mat12 mx = m[0] + x3 * m[1] + x3 * x3 * m[2];
    const Eigen::SelfAdjointEigenSolver<Mat12> kernel(mx.transpose() * mx);
    Eigen::Matrix<double, 12, 1> ks;
    for (int k = 0; k < 12; ++k) ks[k] = std::sqrt(std::max(kernel.eigenvalues()[11 - k], 0.0));
    // The kernel's dimension: the singular values at rounding level; at
    // least one (the eigenvalue is a root), at most the cluster's size.
    int dim = 1;
    while (dim < cluster && ks[11 - dim] <= 1e-7 * ks[0]) ++dim;
    if (dim == 1 && cluster == 1 && !(ks[10] > 1e-7 * ks[0])) {
      out.problem = "a real eigenvalue with a kernel of dimension > 1 (two solutions share an angle)";
      return out;
    }
    out.merged += cluster - dim;  // a double root: one solution counted twice
    const Eigen::Matrix<double, 12, Eigen::Dynamic> basis = kernel.eigenvectors().leftCols(dim);
    std::vector<Eigen::Matrix<double, 12, 1>> vectors;
    if (dim == 1) {
      vectors.push_back(basis.col(0));
    } else {
      // Several solutions share x3: each kernel vector u has u(i+1, j) = x4 u(i, j)
      // and u(i, j+1) = x5 u(i, j), so the shifts restricted to the kernel are
      // d x d matrices whose common eigenvectors give the solutions' vectors.
      Eigen::MatrixXd b0(9, dim), b1(9, dim), c0(8, dim), c1(8, dim);
      for (int i = 0, row = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j, ++row) {
          b0.row(row) = basis.row(3 * i + j);
          b1.row(row) = basis.row(3 * (i + 1) + j);
        }
      for (int i = 0, row = 0; i < 4; ++i)
        for (int j = 0; j < 2; ++j, ++row) {
          c0.row(row) = basis.row(3 * i + j);
          c1.row(row) = basis.row(3 * i + j + 1);
        }
      const Eigen::MatrixXd shift4 = b0.completeOrthogonalDecomposition().solve(b1);
      const Eigen::MatrixXd shift5 = c0.completeOrthogonalDecomposition().solve(c1);
      Eigen::EigenSolver<Eigen::MatrixXd> joint(shift4 + 0.5372131 * shift5, true);
      for (int k = 0; k < dim; ++k) {
        if (std::abs(joint.eigenvalues()[k].imag()) > 1e-7 * (1.0 + std::abs(joint.eigenvalues()[k])))
          continue;  // a complex pair sharing this real x3: not a mode
        const Eigen::VectorXd c = joint.eigenvectors().col(k).real();
        vectors.push_back(basis * c);
      }
    }
    for (const Eigen::Matrix<double, 12, 1>& u : vectors) {
      // x4 = u(i+1, j) / u(i, j), x5 = u(i, j+1) / u(i, j): the best-conditioned ratio.
      double x4 = 0.0, x5 = 0.0, best4 = -1.0, best5 = -1.0;
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
          if (std::abs(u[3 * i + j]) > best4) {
            best4 = std::abs(u[3 * i + j]);
            x4 = u[3 * (i + 1) + j] / u[3 * i + j];
          }
      for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 2; ++j)
          if (std::abs(u[3 * i + j]) > best5) {
            best5 = std::abs(u[3 * i + j]);
            x5 = u[3 * i + j + 1] / u[3 * i + j];
          }
      const double t3 = 2.0 * std::atan(x3) + d[0];
      const double t4 = 2.0 * std::atan(x4) + d[1];
      const double t5 = 2.0 * std::atan(x5) + d[2];
      const pinocchio::SE3 lm = rz(t3) * c[2] * rz(t4) * c[3] * rz(t5) * c[4];
      const Vec14 fl = fourteen(lm.rotation() * z, lm.translation());
      const Eigen::Matrix<double, 8, 1> p = svd.solve(fl - right.col(8));
      // Columns 3 i + j: (cc, cs, c1, sc, ss, s1, 1c, 1s).
      const double t1 = std::atan2(p[5], p[2]), t2 = std::atan2(p[7], p[6]);
      const pinocchio::SE3 rest = rz(t1) * c[0] * rz(t2) * c[1] * lm;
      // rest Rz(t6) C6 = I: Rz(t6) = rest^-1 C6^-1.
      const Eigen::Matrix3d r6 = (rest.inverse() * c6i).rotation();
      const double t6 = std::atan2(r6(1, 0), r6(0, 0));
      const double roles[6] = {t1, t2, t3, t4, t5, t6};
      Eigen::VectorXd angles = q;
      for (int k = 0; k < 6; ++k) angles[passive_[order[k]]] = roles[k];
      out.candidates.push_back(angles);
      out.eigen_imag.push_back(imag);
    }
  }
  return out;
}

}  // namespace modes
}  // namespace lkm
