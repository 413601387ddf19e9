// Path tracking: a continuation of the closed configuration along a path of
// active angles, stopping before singularities, interference and limits.

#pragma once

#include <Eigen/LU>

#include "lkm/engine.hpp"
#include "lkm/fwd.hpp"
#include "lkm/results.hpp"
#include "lkm/settings.hpp"

namespace lkm {

// A continuation along a path of active angles. At each solution it keeps
// the Jacobian and the LU factors of J_p: a step predicts the passive motion
// with them (Eq. 10), corrects by chord iterations, falls back to the damped
// Newton, then refreshes them. Singularity monitor: a reference SVD of the
// normalised J_p and Weyl's inequality |sigma_i(A + E) - sigma_i(A)| <= |E|_F
// bound sigma_min / sigma_max from below, an SVD taken only when the bound
// drops below half the reference ratio or the threshold. Interference: with
// clearance c measured and sum |dq| = s turned since, no two links can have
// touched while reach * s < c, reach = safety * diameter * (1 + 2 turned);
// the clearance is measured again only when a step could break that bound.
struct Tracker {
  Engine& e;
  const Settings& s;
  int n, na;
  VecX angles;
  bool check_interference;
  Clearance clearance;
  double since = 0.0, diameter = 0.0, turned = 0.0, margin;
  // Within the margin of contact a step is taken only if it leads away from it
  // (see step); approaching records that the last one refused did not.
  bool leaving = false, approaching = false;
  Mat6x J, Ja;
  Eigen::PartialPivLU<Mat6> lu;
  Mat6 reference;
  double s_max = 0.0, s_min = 0.0, sigma = 0.0, det_sign = 0.0;
  // What stopped the last failed step.
  StopCause cause = StopCause::none;
  double value = 0.0;
  int joint = -1;
  double joint_value = 0.0;

  // A tracker from a closed configuration start, with or without
  // interference checks. The caller holds the engine's lock (Engine::Lock)
  // while it constructs and runs the tracker.
  Tracker(Engine& engine, const VecX& start, bool interference);

  // At a closed configuration Jlog6 is the identity to within the closure
  // error (1e-8 at most), so the tracker's Jacobian is J_c itself.
  void refresh();
  void set_reference(const Mat6& jp);
  double reach() const { return s.reach_safety * diameter * (1.0 + 2.0 * turned); }
  double exact_sigma() {
    e.evaluate(angles);
    return sigma_ratio(e.paper_passive(e.columns6(J, e.passive_)));
  }
  bool may_touch(double motion, double share);
  bool fail(StopCause c, double v = 0.0) {
    cause = c, value = v;
    return false;
  }

  // Move the actives to target on the current branch; false with the cause set if not.
  bool advance(const VecX& target, StopReason& reason, StopCause& inner, double& inner_value);

  bool step(const VecX& goal);

  // Rows first..last-1 of path; stops at the first row not reached.
  TrackResult run(const RowMatX& path, int first, int last);
};

}  // namespace lkm
