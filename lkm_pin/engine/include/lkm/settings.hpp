// Every constant of the engine by name, and the enums of its outcomes.

#pragma once

namespace lkm {

// Every constant of the solve and the tracker, by name (defaults here only).
struct Settings {
  // A configuration is closed when |e| <= raw_tolerance and |D e| <= tolerance,
  // e the closure error (Pinocchio's log6, (linear; angular)) and D the division
  // of its linear part by the longest stick L.
  double tolerance = 1e-10;
  // For knots beyond about 1e4 units the raw bound is this times L instead.
  double rounding_floor = 1e-14;
  int max_iterations = 60;         // budget of one solve
  double armijo = 1e-4;            // sufficient decrease of the damped Newton step
  double min_step = 1.0 / 1024.0;  // smallest step fraction tried before stagnation
  // sigma_min / sigma_max of the normalised J_p at or below this counts as singular.
  double singular_tolerance = 1e-9;
  // The velocity analysis needs |angular error| + |linear error| / L at most this
  // (lkm_pin.engine sets it from lkm_pin.model.CLOSURE_TOLERANCE).
  double closure_tolerance = 1e-8;
  // Tracking.
  int corrector_iterations = 8;     // Newton budget of one corrector
  int chord_iterations = 4;         // chord iterations tried first,
  double chord_contraction = 0.25;  // each required to shrink the error this much
  double max_joint_step = 0.1;      // largest turn of any joint in one step [rad]
  double reach_safety = 1.5;        // factor on the first-order reach bound
  double remeasure_turn = 0.2;      // the diameter is re-measured after this turn [rad]
  double predicted_share = 0.8;     // share of the clearance a predicted step may use
  double clearance_margin = 1e-3;   // tracking towards contact stops below this times L
  int max_halvings = 12;            // halvings of one step before giving up
  double track_singular_tolerance = 1e-4;  // the tracker's singularity threshold
  double near_singular = 10.0;      // a failure this close to it is called a singularity
  double correction_ratio = 0.25;   // a corrector may move this share of the prediction
  double absolute_step = 1e-7;      // ... plus this [rad]
  // Capsule distances within this times L of the smallest are a tie, decided by
  // the pair order (links (i, j) ascending), the same on every machine.
  double tie_tolerance = 1e-12;
  // The branch solve (branch.hpp): Newton's answer is taken without tracking
  // only for lines of active angles up to branch_reach long (largest joint
  // change [rad]) whose answer keeps the sign of det J_p and lies within
  // branch_residual [rad] of the estimate of the branch's end (third order
  // from home, the trapezoid from any other start); otherwise the line is
  // tracked in rows continuation_step [rad] apart. Lines longer than
  // max_line [rad] are not tracked.
  double branch_reach = 1.0;
  double branch_residual = 0.1;
  double continuation_step = 0.05;
  double max_line = 100.0;
};

// Why a solve ended (singular: converged, but J_p is singular there; only
// batches report it, a single solve's caller checks regular()).
enum class SolveStatus { converged = 0, budget = 1, stagnated = 2, singular = 3 };

// Why a track stopped: the kind, for programs.
enum class StopReason { none = 0, singularity, interference, joint_limit, no_convergence };

// ... and the precise cause, for the message.
enum class StopCause {
  none = 0,
  sigma,          // sigma_min / sigma_max of J_p would fall below the threshold
  determinant,    // det J_p changes sign within the step
  clearance,      // two links could touch
  limit,          // a joint would leave its limits
  corrector,      // the corrector did not converge
  joint_step,     // a joint would turn too far in one step
  branch          // the corrector moved too far from the prediction
};


// Whether a velocity result holds.
enum class VelocityStatus { ok = 0, not_closed = 1, singular = 2, not_finite = 3 };

}  // namespace lkm
