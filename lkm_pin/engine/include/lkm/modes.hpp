// Every assembly mode of a closed chain with six passive revolute joints, by
// the elimination of Raghavan and Roth (1993) to a generalized eigenvalue
// problem, written for joint axes given as screws rather than DH parameters.
//
// With the active angles fixed, the loop is a 6R chain. Give each passive
// joint k a frame F_k (z along its axis, origin on it, from its home screw)
// and write the fixed motion between passive joints k and k+1 (the active
// joints between them, exp6 of their screws times their angles) as
// A_k. The loop closes when
//
//   Rz(t1) C1 Rz(t2) C2 Rz(t3) C3 Rz(t4) C4 Rz(t5) C5 Rz(t6) C6 = I,
//   C_k = F_k^-1 A_k F_(k+1),
//
// the roles 1..6 being the passive joints taken cyclically from a chosen
// first one. Rearranged as
//
//   Rz(t3) C3 Rz(t4) C4 Rz(t5) C5 Rz(t6) = C2^-1 Rz(-t2) C1^-1 Rz(-t1) C6^-1
//
// and applied to the direction z and the point 0 of joint 6's frame (which
// Rz(t6) leaves alone), both sides give a line (l, p); the 14 functions
// l, p, p.p, p.l, p x l, (p.p) l - 2 (p.l) p of each side are linear in the
// products g(t3) g(t4) g(t5) on the left and g(t1) g(t2) on the right,
// g(t) = (cos t, sin t, 1) (Raghavan and Roth's observation; here the
// coefficients are found by exact interpolation on the 3-point grids
// t in {0, 2pi/3, 4pi/3}, not by symbolic expansion). The 6 combinations of
// the 14 equations that annihilate the 8 non-constant right-hand products
// (the left null space of their 14 x 8 coefficient matrix) leave 6
// equations in t3, t4, t5. With half-angle tangents x = tan((t - d) / 2)
// (d a fixed offset, so that no real angle sits at x = infinity) and the
// equations multiplied by x4 as well, they read M(x3) u = 0, M a 12 x 12
// matrix quadratic in x3 and u the monomials x4^i x5^j (i <= 3, j <= 2).
// Every closed configuration makes det M(x3) = 0 with u != 0, so every one is
// an eigenvalue x3 of the 24 x 24 companion pencil; det M has degree 24, and
// (1 + x3^2)^4 divides it (eight eigenvalues at +-i that no angle gives).
// The other 16 are the complex solutions of the chain, the real ones among
// them the assembly modes. Each real eigenvalue's kernel vector gives t4
// and t5, a least-squares solve of the 8 right-hand products gives t1 and
// t2, and the loop gives t6; the engine then polishes each by Newton.
//
// Real eigenvalues that coincide are solved once: a kernel of dimension d
// holds d solutions sharing t3 (found as the common eigenvectors of the
// monomial shifts x4 and x5 restricted to the kernel), a kernel smaller than
// the cluster is a double root (two modes meeting).
//
// What is checked, so that a degenerate case is reported and not counted:
// the 14 x 8 matrix has rank 8; the pencil is regular (det M not identically
// zero: M at a fixed x3 is invertible); no eigenvalue at infinity and at
// least eight at +-i (more for a special chain, which then has fewer than
// 16 complex solutions). The engine then requires every real candidate to
// polish. A failed check is retried with another first joint, the other
// direction around the loop and other offsets (24 attempts); when every
// attempt fails, the distinct problems are reported.

#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include <pinocchio/spatial.hpp>

namespace lkm {
namespace modes {

typedef Eigen::Matrix<double, 14, 1> Vec14;
typedef Eigen::Matrix<double, 12, 12> Mat12;

//: Imaginary part of t3 below which an eigenvalue is a real candidate [rad].
constexpr double kRealTolerance = 1e-6;
//: Distance from +-i within which an eigenvalue is one of the eight spurious ones.
constexpr double kSpuriousTolerance = 1e-6;
//: |x3| above which an eigenvalue counts as infinite.
constexpr double kInfinite = 1e7;
//: Relative singular values below which a matrix counts as rank deficient.
constexpr double kRank = 1e-9;

struct Elimination {
  std::vector<Eigen::VectorXd> candidates;  // loop order, active angles as given
  std::vector<double> eigen_imag;           // |Im t3| of each candidate's eigenvalue
  int complex_count = 0;   // finite eigenvalues other than the eight at +-i
  int real_count = 0;      // of which real (candidates)
  int spurious = 0;        // eigenvalues at +-i (8 for a general chain)
  int merged = 0;          // real eigenvalues of a double root, beyond the first
  int first = 0;           // which passive joint had role 1
  bool reversed = false;   // whether the roles ran backwards around the loop
  std::string problem;     // empty when every check passed
};

class Eliminator {
 public:
  // screws: the home loop Jacobian (6 x n, rows (w; v), fixed frame), scale the
  // longest stick (lengths are divided by it), passive the six passive joints
  // in ascending loop order.
  Eliminator(const Eigen::Matrix<double, 6, Eigen::Dynamic>& screws, double scale,
             const std::vector<int>& passive);

  // Six first joints, two directions around the loop, two sets of offsets.
  int attempts() const { return 24; }

  // The elimination at the active angles of q (its passive entries are
  // ignored), attempt k choosing the first joint, the direction and the offsets.
  Elimination run(const Eigen::VectorXd& q, int attempt) const;

 private:
  int n_;
  std::vector<int> passive_;
  std::vector<pinocchio::Motion> twists_;
  std::vector<pinocchio::SE3> frames_;
  Eigen::Matrix3d grid_inverse_;
  double grid_[3];
};

}  // namespace modes
}  // namespace lkm
