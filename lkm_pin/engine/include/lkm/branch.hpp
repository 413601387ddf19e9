// The branch solve: the closed configuration on the branch through a closed
// start (home unless a guess is given).
//
// The branch of a start q0 at active angles a is the configuration that
// tracking the straight line of active angles from those of q0 to a reaches
// (the angles as given, not wrapped: a line from 0 to 4 rad is that line).
// The fast path is the Newton solve (from home: Engine::solve_from_home, the
// solve of Engine::close; from another start: Newton from its first-order
// prediction). Its answer is taken only when
//   - the line is at most branch_reach long (largest active change),
//   - the answer is closed, regular and within the limits,
//   - det J_p has the sign it has at the start (tracking never changes it:
//     the tracker stops before a sign change), and
//   - the answer's passive angles lie within branch_residual of the
//     third-order estimate of the branch's end from its derivatives at both
//     ends, q_p(1) ~ q_p(0) + 2/3 T0 d + 1/6 d' C d + 1/3 T1 d (T0, T1 the
//     tangents of Eq. 10 at the start and at the answer, C the home
//     curvature the prediction uses, d the active change), angle by angle
//     after wrapping; from a start other than home the trapezoid estimate
//     q_p(0) + (T0 + T1) d / 2.
// Otherwise the line is tracked (the Tracker, rows continuation_step apart)
// and the configuration reached is polished by Newton at exactly a. An answer
// taken from the fast path whose passive angles are whole turns away from the
// estimate is moved by those turns, so that it is the configuration tracking
// reaches, not only its pose.

#pragma once

#include <limits>

#include "lkm/engine.hpp"
#include "lkm/fwd.hpp"
#include "lkm/results.hpp"

namespace lkm {

enum class BranchPath { newton = 0, continuation = 1, stopped = 2, not_closed = 3, too_long = 4 };

struct BranchResult {
  BranchPath path = BranchPath::stopped;
  // The answer's Newton solve (fast path or polish); for not_closed the failed
  // closing of the guess at its own active angles.
  SolveResult solve;
  TrackResult track;        // the continuation's outcome (its rows are not kept)
  bool tracked = false;     // whether the line was tracked
  VecX start;               // the closed configuration the line starts from
  double line = 0.0;        // the line's length: the largest active change [rad]
  double fraction = 0.0;    // the share of the line reached
  bool fast_tried = false;  // whether the fast path ran
  int fast_iterations = 0;  // ... its Newton iterations
  double residual = std::numeric_limits<double>::quiet_NaN();  // ... its distance from the estimate
  bool det_same = false;    // ... whether its det J_p had the start's sign
  bool ok() const { return path == BranchPath::newton || path == BranchPath::continuation; }
};

struct BranchBatch {
  RowMatX configurations;  // NaN rows where no closed configuration on the branch
  Eigen::VectorXi path;    // BranchPath of each row
  Eigen::VectorXi ok;      // 1 where the row has a closed, regular answer within the limits
  int first_failure = -1;  // the first row without one, and its result
  BranchResult failure;
};

// The closed configuration for actives a on the branch through guess (home
// if null); the caller holds the engine's lock.
BranchResult branch_solve(Engine& e, const VecX& a, const VecX* guess, bool interference);

// Whether a branch result answers: on a path, closed, regular and within the limits.
bool answered(const Engine& e, const BranchResult& b);

// branch_solve with its inputs checked, under the engine's lock.
BranchResult solve_branch(Engine& e, const VecX& actives, const VecX* guess, bool interference);

// Many branch solves from one start (home if null): a row per line of (k, n - 6)
// actives, under the engine's lock.
BranchBatch solve_branch_batch(Engine& e, const RowMatX& A, const VecX* guess, bool interference);

}  // namespace lkm
