// The branch solve (see lkm/branch.hpp).

#include "lkm/branch.hpp"

#include <cmath>
#include <stdexcept>

#include <Eigen/LU>

#include "lkm/tracker.hpp"

namespace lkm {

namespace {

bool within_limits(const Engine& e, const VecX& q) {
  for (int i = 0; i < e.n(); ++i)
    if (q[i] < e.low_[i] || q[i] > e.high_[i]) return false;
  return true;
}

// A stop before the first step (fraction 0).
void stop_at_start(BranchResult& b, StopReason reason, StopCause cause, double value, double sigma) {
  b.path = BranchPath::stopped;
  b.track.reason = reason;
  b.track.cause = cause;
  b.track.value = value;
  b.track.sigma = sigma;
  b.track.last_configuration = b.start;
}

}  // namespace

BranchResult branch_solve(Engine& e, const VecX& a, const VecX* guess, bool interference) {
  const Settings& s = e.settings();
  const int n = e.n(), na = n - 6;
  BranchResult b;
  b.start = VecX::Zero(n);
  const bool home = guess == nullptr || (guess->array() == 0.0).all();  // home given as a guess too
  if (!home) {
    // A guess that is not closed is closed first, by Newton at its own active angles.
    b.start = *guess;
    e.evaluate(b.start);
    if (!e.converged()) {
      VecX own(na);
      for (int k = 0; k < na; ++k) own[k] = b.start[e.active_[k]];
      SolveResult r = e.solve_from(own, b.start, s.max_iterations);
      if (!r.converged()) {
        b.path = BranchPath::not_closed;
        b.solve = r;
        return b;
      }
      b.start = r.angles;
    }
  }
  VecX a0(na);
  for (int k = 0; k < na; ++k) a0[k] = b.start[e.active_[k]];
  const VecX d = a - a0;
  b.line = d.cwiseAbs().maxCoeff();
  if (!(b.line <= s.max_line)) {
    b.path = BranchPath::too_long;
    return b;
  }
  if (b.line == 0.0) {  // the start itself (the caller checks J_p and the limits there)
    b.solve = e.solve_from(a, b.start, s.max_iterations);
    b.path = BranchPath::newton;
    b.fraction = 1.0;
    return b;
  }
  // The start: within the limits and regular, its tangent and sign of det J_p.
  for (int i = 0; i < n; ++i) {
    if (b.start[i] < e.low_[i] || b.start[i] > e.high_[i]) {
      b.track.joint = i, b.track.joint_value = b.start[i];
      stop_at_start(b, StopReason::joint_limit, StopCause::limit, 0.0, 0.0);
      return b;
    }
  }
  Mat6x start_tangent;
  const Mat6x& T0 = home ? e.tangent_ : start_tangent;
  double det0, sigma0;
  if (home) {
    det0 = e.home_det_sign_, sigma0 = e.home_sigma_;
  } else {
    e.evaluate(b.start);
    const Mat6x& J = e.constraint_jacobian();
    const Mat6 jp = e.columns6(J, e.passive_);
    Eigen::FullPivLU<Mat6> lu(jp);
    det0 = sign_of(lu.determinant());
    sigma0 = sigma_ratio(e.paper_passive(jp));
    if (lu.isInvertible()) start_tangent = -lu.solve(e.columns(J, e.active_));
  }
  if (!(sigma0 >= s.track_singular_tolerance) || T0.cols() != na) {
    stop_at_start(b, StopReason::singularity, StopCause::sigma, sigma0, sigma0);
    return b;
  }
  if (!interference && b.line <= s.branch_reach) {
    b.fast_tried = true;
    SolveResult r;
    if (home) {
      r = e.solve_from_home(a, s.max_iterations);
    } else {
      VecX g = b.start;
      const Vec6 predicted = T0 * d;
      for (int k = 0; k < 6; ++k) g[e.passive_[k]] += predicted[k];
      r = e.solve_from(a, g, s.max_iterations);
    }
    b.fast_iterations = r.iterations;
    if (r.converged() && e.regular(r) && within_limits(e, r.angles)) {
      const Vec6 last = e.tangent_at_solution(d);
      const Vec6 first = T0 * d;
      Vec6 estimate;
      if (home) {
        // The second-order prediction solve_from_home started from (of the actives
        // wrapped, the same within rounding on a line of at most pi).
        const Vec6 predicted = b.line <= M_PI ? e.last_prediction_ : e.prediction(d);
        estimate = (2.0 / 3.0) * first + (1.0 / 3.0) * (predicted - first) + (1.0 / 3.0) * last;
      } else {
        for (int k = 0; k < 6; ++k) estimate[k] = b.start[e.passive_[k]];
        estimate += 0.5 * (first + last);
      }
      const double turn = 2.0 * M_PI;
      double residual = 0.0;
      Vec6 turns;
      for (int k = 0; k < 6; ++k) {
        const double off = r.angles[e.passive_[k]] - estimate[k];
        const double w = std::abs(off) <= M_PI ? off : wrap(off);
        residual = std::max(residual, std::abs(w));
        turns[k] = std::round((off - w) / turn);
      }
      b.residual = residual;
      b.det_same = e.det_sign_ == det0;
      if (b.det_same && residual <= s.branch_residual) {
        bool accepted = true;
        if (!turns.isZero()) {  // whole turns from the branch's angles: move by them
          for (int k = 0; k < 6; ++k) r.angles[e.passive_[k]] -= turn * turns[k];
          e.evaluate(r.angles);
          r.error_norm = e.raw_, r.normalised_error = e.merit_;
          accepted = e.converged() && within_limits(e, r.angles);
        }
        if (accepted) {
          b.solve = std::move(r);
          b.path = BranchPath::newton;
          b.fraction = 1.0;
          return b;
        }
      }
    }
  }
  // Continuation along the line, then Newton at exactly a.
  const int rows = std::max(2, int(std::ceil(b.line / s.continuation_step)) + 1);
  RowMatX path(rows, na);
  for (int t = 0; t < rows; ++t) path.row(t) = (a0 + (double(t) / double(rows - 1)) * d).transpose();
  path.row(rows - 1) = a.transpose();
  Tracker tracker(e, b.start, interference);
  if (interference && tracker.clearance.distance <= 0.0) {
    b.track.clearance = tracker.clearance;
    stop_at_start(b, StopReason::interference, StopCause::clearance, tracker.clearance.distance,
                  tracker.sigma);
    return b;
  }
  b.tracked = true;
  b.track = tracker.run(path, 1, rows);
  b.track.configurations.resize(0, n);
  if (b.track.stopped()) {
    const VecX& last = b.track.last_configuration;
    double along = 0.0;
    for (int k = 0; k < na; ++k) along += (last[e.active_[k]] - a0[k]) * d[k];
    b.fraction = along / d.squaredNorm();
    b.path = BranchPath::stopped;
    return b;
  }
  b.fraction = 1.0;
  b.solve = e.solve_from(a, tracker.angles, s.max_iterations);
  b.path = BranchPath::continuation;
  return b;
}

bool answered(const Engine& e, const BranchResult& b) {
  return b.ok() && b.solve.converged() && e.regular(b.solve) && within_limits(e, b.solve.angles);
}

BranchResult solve_branch(Engine& e, const VecX& actives, const VecX* guess, bool interference) {
  const VecX a = e.check_active(actives);
  VecX start;
  if (guess != nullptr) start = e.check(*guess);
  Engine::Lock lock(e);
  return branch_solve(e, a, guess == nullptr ? nullptr : &start, interference);
}

BranchBatch solve_branch_batch(Engine& e, const RowMatX& A, const VecX* guess, bool interference) {
  if (A.cols() != e.n() - 6 || !A.allFinite())
    throw std::invalid_argument("(k, n - 6) finite actives needed");
  const bool home = guess == nullptr;
  VecX start;
  if (!home) start = e.check(*guess);
  const Eigen::Index k = A.rows();
  BranchBatch out;
  out.configurations.resize(k, e.n());
  out.path.resize(k);
  out.ok.resize(k);
  Engine::Lock lock(e);
  for (Eigen::Index t = 0; t < k; ++t) {
    BranchResult b = branch_solve(e, A.row(t).transpose(), home ? nullptr : &start, interference);
    const bool ok = answered(e, b);
    out.path[t] = int(b.path);
    out.ok[t] = ok ? 1 : 0;
    if (ok) {
      out.configurations.row(t) = b.solve.angles.transpose();
    } else {
      out.configurations.row(t).setConstant(std::numeric_limits<double>::quiet_NaN());
      if (out.first_failure < 0) out.first_failure = int(t), out.failure = b;
    }
  }
  return out;
}

}  // namespace lkm
