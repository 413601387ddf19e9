// Path tracking (see lkm/tracker.hpp).

#include "lkm/tracker.hpp"

#include <algorithm>
#include <cmath>

#include <Eigen/SVD>

namespace lkm {

Tracker::Tracker(Engine& engine, const VecX& start, bool interference)
    : e(engine),
      s(engine.settings()),
      n(engine.n()),
      na(engine.n() - 6),
      angles(start),
      check_interference(interference),
      margin(engine.settings().clearance_margin * engine.scale_) {
  if (check_interference) clearance = e.measure(angles);
  e.evaluate(angles);
  diameter = e.diameter_here();
  refresh();
  set_reference(e.paper_passive(e.columns6(J, e.passive_)));
  const double det = lu.determinant();
  det_sign = det > 0 ? 1.0 : (det < 0 ? -1.0 : 0.0);
}

void Tracker::refresh() {
  J = e.constraint_jacobian();
  Ja = e.columns(J, e.active_);
  lu.compute(e.columns6(J, e.passive_));
}

void Tracker::set_reference(const Mat6& jp) {
  Eigen::JacobiSVD<Mat6> svd(jp);
  const Vec6 sv = svd.singularValues();
  reference = jp, s_max = sv[0], s_min = sv[5];
  sigma = s_max > 0.0 ? s_min / s_max : 0.0;
}

bool Tracker::may_touch(double motion, double share) {
  if (reach() * (since + motion) < share * clearance.distance) return false;
  if (since > 0.0) {
    clearance = e.measure(angles);
    since = 0.0;
    return reach() * motion >= share * clearance.distance;
  }
  return true;
}

bool Tracker::advance(const VecX& target, StopReason& reason, StopCause& inner, double& inner_value) {
  VecX start(na);
  for (int k = 0; k < na; ++k) start[k] = angles[e.active_[k]];
  double done = 0.0, piece = 1.0;
  inner = StopCause::none;
  while (true) {
    const VecX goal =
        done + piece >= 1.0 ? target : VecX(start + (done + piece) * (target - start));
    leaving = check_interference && clearance.distance < margin;
    if (step(goal)) {
      done += piece;
      if (done >= 1.0) return true;
      piece = std::min(2.0 * piece, 1.0 - done);
      continue;
    }
    if (cause == StopCause::sigma || cause == StopCause::determinant) {
      reason = StopReason::singularity;
      return false;
    }
    if (cause == StopCause::clearance && clearance.distance < margin) {
      if (!leaving) continue;  // now within the margin: the same step, as a way out
      if (approaching) {
        reason = StopReason::interference;
        return false;
      }
      // Away from contact, but too long a step to rule out passing through: halve.
    }
    piece /= 2.0;
    if (piece < std::pow(0.5, s.max_halvings)) {
      if (cause == StopCause::clearance) {
        reason = StopReason::interference;
        return false;
      }
      if (cause == StopCause::limit) {
        reason = StopReason::joint_limit;
        return false;
      }
      // The corrector fails on the smallest step: near a fold it does, say so.
      const double sg = exact_sigma();
      if (sg < s.near_singular * s.track_singular_tolerance) {
        inner = cause, inner_value = value;
        cause = StopCause::sigma, value = sg;
        reason = StopReason::singularity;
        return false;
      }
      reason = StopReason::no_convergence;
      return false;
    }
  }
}

bool Tracker::step(const VecX& goal) {
  VecX d_active(na);
  for (int k = 0; k < na; ++k) d_active[k] = goal[k] - angles[e.active_[k]];
  const Vec6 predicted = -lu.solve(Ja * d_active);
  // A step whose prediction turns a joint so far that the corrected motion
  // must exceed max_joint_step (or stray from the prediction) is refused
  // before any correction: it would fail either check after it.
  const double predicted_turn = std::max(predicted.cwiseAbs().maxCoeff(), d_active.cwiseAbs().maxCoeff());
  if ((1.0 - s.correction_ratio) * predicted_turn - s.absolute_step > s.max_joint_step)
    return fail(StopCause::joint_step, predicted_turn);
  if (leaving && since > 0.0) clearance = e.measure(angles), since = 0.0;
  if (check_interference && !leaving &&
      may_touch(predicted.cwiseAbs().sum() + d_active.cwiseAbs().sum(), s.predicted_share))
    return fail(StopCause::clearance);
  VecX an = angles;
  for (int k = 0; k < na; ++k) an[e.active_[k]] = goal[k];
  for (int k = 0; k < 6; ++k) an[e.passive_[k]] += predicted[k];
  e.evaluate(an);
  double raw = e.raw_, merit = e.merit_;
  VecX trial(n);
  for (int i = 0; i < s.chord_iterations; ++i) {
    if (e.converged(raw, merit)) break;
    const Vec6 correction = -lu.solve(e.error());
    trial = an;
    for (int k = 0; k < 6; ++k) trial[e.passive_[k]] += correction[k];
    e.evaluate(trial);
    if (!(e.merit_ <= s.chord_contraction * merit)) break;
    an.swap(trial);
    raw = e.raw_, merit = e.merit_;
  }
  if (!e.converged(raw, merit)) {
    e.evaluate(an);
    bool stagnated = false;
    e.newton(an, s.corrector_iterations, true, stagnated);
    if (!e.converged()) return fail(StopCause::corrector, e.raw_);
  }
  for (int i = 0; i < n; ++i) {
    if (an[i] < e.low_[i] || an[i] > e.high_[i]) {
      joint = i, joint_value = an[i];
      return fail(StopCause::limit);
    }
  }
  const VecX motion = (an - angles).cwiseAbs();
  if (motion.maxCoeff() > s.max_joint_step) return fail(StopCause::joint_step, motion.maxCoeff());
  const double moved = motion.sum();
  Clearance end;
  if (leaving) {
    // Near contact the motion bound alone refuses every step, whichever way it
    // goes. A step whose end is further from contact is safe if it is short
    // enough that the clearance, which changes by at most reach * moved along
    // it, cannot reach zero between two positive ends: reach * moved < d0 + d1.
    end = e.measure(an);
    approaching = !(end.distance > clearance.distance);
    if (approaching || reach() * moved >= s.predicted_share * (clearance.distance + end.distance))
      return fail(StopCause::clearance);
  } else if (check_interference && may_touch(moved, 1.0)) {
    return fail(StopCause::clearance);
  }
  double correction_size = 0.0;
  for (int k = 0; k < 6; ++k)
    correction_size =
        std::max(correction_size,
                 std::abs(an[e.passive_[k]] - angles[e.passive_[k]] - predicted[k]));
  if (correction_size > s.correction_ratio * predicted.cwiseAbs().maxCoeff() + s.absolute_step)
    return fail(StopCause::branch, correction_size);
  // The data hold the corrected (closed) configuration's kinematics.
  const Mat6x Jn = e.constraint_jacobian();
  const Mat6 jpn = e.columns6(Jn, e.passive_);
  Eigen::PartialPivLU<Mat6> lun(jpn);
  const Mat6 jp = e.paper_passive(jpn);
  const double gap = (jp - reference).norm();
  double sg = (s_min - gap) / (s_max + gap);
  const bool exact = sg < std::max(s.track_singular_tolerance, 0.5 * sigma);
  Vec6 values;
  if (exact) {
    values = Eigen::JacobiSVD<Mat6>(jp).singularValues();
    sg = values[0] > 0.0 ? values[5] / values[0] : 0.0;
  }
  const double det = lun.determinant();
  const double sign = det > 0 ? 1.0 : (det < 0 ? -1.0 : 0.0);
  if (sign != det_sign) return fail(StopCause::determinant, sg);
  if (sg < s.track_singular_tolerance) return fail(StopCause::sigma, sg);
  if (exact) reference = jp, s_max = values[0], s_min = values[5], sigma = sg;
  angles.swap(an);
  J = Jn, Ja = e.columns(Jn, e.active_), lu = lun;
  if (leaving) clearance = end, since = 0.0;
  if (check_interference) {
    if (!leaving) since += moved;
    turned += moved;
    if (turned > s.remeasure_turn) diameter = e.diameter_here(), turned = 0.0;
  }
  return true;
}

TrackResult Tracker::run(const RowMatX& path, int first, int last) {
  TrackResult r;
  r.configurations.resize(std::max(0, last - first), n);
  int row = first;
  for (; row < last; ++row) {
    StopCause inner = StopCause::none;
    double inner_value = 0.0;
    StopReason reason = StopReason::none;
    if (!advance(path.row(row).transpose(), reason, inner, inner_value)) {
      r.reason = reason, r.cause = cause, r.value = value;
      r.inner = inner, r.inner_value = inner_value;
      r.joint = joint, r.joint_value = joint_value;
      if (reason == StopReason::interference) r.clearance = clearance;
      break;
    }
    r.configurations.row(row - first) = angles.transpose();
  }
  r.rows = row - first;
  r.configurations.conservativeResize(r.rows, n);
  r.last_configuration = angles;
  if (r.stopped()) r.sigma = exact_sigma();
  return r;
}

}  // namespace lkm
