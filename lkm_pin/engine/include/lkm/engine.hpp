// The closure engine of one closed revolute chain and one actuation: the
// loop-closure solve, the velocity analysis (Eq. 10), the assembly modes and
// the link clearance, on Pinocchio's kinematics, constraint and collision
// code. The state of every iteration is the vector of loop angles, so what
// is returned is exactly the point that was evaluated.
//
// Thread safety: an Engine owns its Pinocchio data (one for the solve, one
// for the clearance) and its capsules' placements; a mutex serialises its
// operations.

#pragma once

#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include <pinocchio/multibody.hpp>
#include <pinocchio/geometry.hpp>
#include <pinocchio/constraints.hpp>

#include "lkm/fwd.hpp"
#include "lkm/results.hpp"
#include "lkm/settings.hpp"

namespace lkm {

class Capsules;
namespace modes {
class Eliminator;
struct Elimination;
}  // namespace modes

// A candidate mode may move this far [rad] when polished; modes closer than
// kModeDistinction [rad] in every angle are one.
constexpr double kModePolishDistance = 1e-3;
constexpr double kModeDistinction = 1e-6;

class Engine {
 public:
  // model: the open tree (every joint revolute, nv = n); weld: the 6D
  // closure; geometry: one capsule per link, capsule_links[g] the link of
  // geometry object g; joint_ids[i]: Pinocchio's joint id of loop joint i;
  // end_effector_frame: the end-effector link's frame id; length_scale: the
  // longest stick L (the unit of the normalised errors); limits: (n, 2)
  // lower and upper limits [rad]; active: the n - 6 active joints (loop
  // indices). Copies what it needs. Throws std::invalid_argument for
  // inconsistent arguments.
  Engine(const pinocchio::Model& model, const pinocchio::FrameAnchorConstraintModel& weld,
         const pinocchio::GeometryModel& geometry, const std::vector<int>& joint_ids,
         const std::vector<int>& capsule_links, int end_effector_frame, double length_scale,
         const Eigen::MatrixXd& limits, const std::vector<int>& active, const Settings& settings);
  ~Engine();
  Engine(const Engine&) = delete;
  Engine& operator=(const Engine&) = delete;

  int n() const { return int(joint_ids_.size()); }
  const Settings& settings() const { return s_; }
  double raw_tolerance() const { return raw_tolerance_; }

  // ---------------------------------------------------------------- kinematics

  // Kinematics and the weld's position error at the loop angles; both norms.
  // The weld frames, their relative placement and its log6 are those of
  // FrameAnchorConstraintModel::calc; calc itself also computes velocity and
  // acceleration errors and four action matrices, which a position solve does
  // not use and which cost more than half of an evaluation (1.0 of 1.8 us,
  // measured by primitive_times). The tests compare this error with calc's.
  // The joint Jacobians are computed only when a Jacobian is asked for
  // (jacobians()), from the kinematics already there: trial points of the
  // line search and the chord iterations need the error alone.
  void evaluate(const VecX& angles);
  bool converged() const { return converged(raw_, merit_); }
  bool converged(double raw, double merit) const {
    return raw <= raw_tolerance_ && merit <= s_.tolerance;
  }
  const Vec6& error() const { return weld_data_.constraint_position_error; }

  // d e / d q (6 x n, loop columns) after evaluate: Jlog6((c1Mc2)^-1) J_c.
  const Mat6x& derivative();

  // Its passive columns alone (6 x 6), for the Newton step.
  Mat6 passive_derivative();

  // The joint Jacobians (data.J) at the evaluated configuration.
  void jacobians();

  // J_c in loop columns after evaluate.
  const Mat6x& constraint_jacobian();

  // The paper's loop Jacobian (Eq. 7, (w; v) rows, fixed frame) after evaluate:
  // J = P (-oX_c1) J_c, P the swap of halves.
  const Mat6x& loop_jacobian_here();

  double normalised_error_here() const {
    const Vec6& e = weld_data_.constraint_position_error;
    return e.head<3>().norm() / scale_ + e.tail<3>().norm();
  }

  // The paper's normalised J_p up to sign and row swap, from d e / d q_p.
  Mat6 paper_passive(const Mat6& jp) const {
    return weights_.asDiagonal() * (weld_data_.oMc1.toActionMatrix() * jp);
  }

  // ---------------------------------------------------------------- operations

  // Each operation checks its inputs and holds the engine's mutex.

  // The closure error e = log6(c1Mc2), (linear; angular).
  Vec6 closure_error(const VecX& angles);

  // |angular error| + |linear error| / L.
  double closure_norm(const VecX& angles);

  // The loop Jacobian J (6 x n, Eq. 7) and the normalised closure error at angles.
  LoopJacobian loop_jacobian(const VecX& angles);

  // d e / d q in loop columns, (linear; angular) rows.
  Eigen::MatrixXd closure_error_jacobian(const VecX& angles);

  // Velocity results carry a VelocityStatus (the configuration not closed:
  // normalised error above closure_tolerance; J_p singular: sigma_min /
  // sigma_max at most singular_tolerance; a result not finite: rates too
  // large), with sigma and the normalised closure error.
  VelocityStatus status_of(double norm, double sigma, const VecX& values) const;

  // All joint rates from the active ones (Eq. 10).
  VelocityResult joint_rates(const VecX& angles, const VecX& active_rates);

  // The twist (w; v_O) of the end-effector link.
  VelocityResult end_effector_twist(const VecX& angles, const VecX& active_rates);

  // Batches: (k, n) configurations and (k, n - 6) active rates; per row as
  // above, the status as an int array (VelocityStatus values).
  BatchResult joint_rates_batch(const RowMatX& Q, const RowMatX& R);

  BatchResult end_effector_twist_batch(const RowMatX& Q, const RowMatX& R);

  // Damped Newton from a guess (its active angles replaced), or from home
  // moved along its tangent and then from home itself (guess null).
  SolveResult solve(const VecX& actives, const VecX* guess, int max_iterations);

  // The configuration of a solve from home when it converged with a regular
  // J_p and within the limits, else nothing (the caller then asks solve() why).
  std::optional<VecX> close(const VecX& actives);

  // Many solves from home: (k, n) angles (NaN rows where no closed
  // configuration with a regular J_p was found) and each one's SolveStatus.
  BatchSolution solve_batch(const RowMatX& A, int max_iterations);

  // Whether J_p is regular at a converged solution: the certified bound, else an SVD.
  bool regular(const SolveResult& r) const {
    return r.sigma_bound > s_.singular_tolerance ||
           sigma_ratio(r.passive_matrix) > s_.singular_tolerance;
  }

  // Every real closed configuration at these actives: the elimination of
  // modes.hpp, each candidate polished by Newton; an attempt whose checks or
  // polishing fail is retried with another first joint and other offsets.
  ModeResult assembly_modes(const VecX& actives);

  ModeResult polish(const modes::Elimination& e);

  // The smallest clearance between non-adjacent links at angles.
  Clearance clearance(const VecX& angles);

  // Every pair's capsule distance at angles (in pair order).
  VecX distances(const VecX& angles);

  // The (n, 3) joint positions and the end-effector placement (4 x 4) at angles.
  Placements placements(const VecX& angles);

  // Seconds per call of each primitive of one Newton iteration, at angles,
  // by name (benchmarks/bench_engine.py reports them).
  std::vector<std::pair<std::string, double>> primitive_times(const VecX& angles, int count);

  // ---------------------------------------------------------------- internals

  // The engine's mutex, held by each operation (a caller that runs an
  // algorithm on the engine directly, as the tracker does, holds it).
  struct Lock {
    std::lock_guard<std::mutex> guard;
    explicit Lock(Engine& e) : guard(e.mutex_) {}
  };

  // Every input is checked here (size and finiteness): the Python layer passes
  // arrays of the right type straight through and words the error itself.
  const VecX& check(const VecX& angles) const;
  const VecX& check_active(const VecX& values) const;
  void check_batch(const RowMatX& Q, const RowMatX& R) const;

  void to_pinocchio(const VecX& angles, VecX& q) const;

  Mat6x columns(const Mat6x& m, const std::vector<int>& cols) const;
  Mat6 columns6(const Mat6x& m, const std::vector<int>& cols) const;

  // Joint rates at the evaluated configuration. Returns sigma_min / sigma_max
  // of the normalised J_p when it is at most singular_tolerance (the rates are
  // then NaN) or close to it, else a certified lower bound on it.
  double rates_here(const VecX& active_rates, VecX& rates);

  // The end-effector twist (w; v_O) for joint rates, kinematics evaluated.
  Vec6 twist_here(const VecX& rates);

  // The joint rates (twist false) or the end-effector twist for active rates,
  // at the evaluated configuration, with their status; and a batch of them.
  VelocityResult velocity_here(const VecX& active_rates, bool twist);
  BatchResult velocity_batch(const RowMatX& Q, const RowMatX& R, bool twist);

  // Damped Newton on the passive joints from angles (evaluated unless told).
  // Returns the iterations; stagnated is set when no step fraction down to
  // min_step reduces the normalised error. The data hold the kinematics of
  // the returned angles.
  int newton(VecX& angles, int max_iterations, bool evaluated, bool& stagnated);

  void finish(SolveResult& r, VecX& angles, int iterations, bool stagnated);

  // (d q_p / d q_a) d (Eq. 10) at the configuration finish() last saw, from
  // the inverse it kept: -J_p^-1 J_a d = -(W X J_p)^-1 (W X J_a d).
  Vec6 tangent_at_solution(const VecX& d) const;

  SolveResult solve_from(const VecX& a, VecX angles, int max_iterations);

  // The passive angles predicted from home to second order,
  //   q_p(a) = T a + 1/2 sum_k a_k (dT/da_k) a,
  // T the home tangent (Eq. 10) and dT/da_k its derivative, by central
  // differences of the tangent at the closed configurations of the actives
  // +-h e_k (solved once, on first use, from the first-order prediction).
  // The start error is then third order in a: one Newton iteration fewer
  // within +-0.2 rad.
  Vec6 prediction(const VecX& a);

  SolveResult solve_from_home(const VecX& a, int max_iterations);

  // The capsules placed at angles, on data of their own (the solve's data are untouched).
  void place_capsules(const VecX& angles);

  // The smallest clearance, with the tie-break of pair order (see Capsules).
  Clearance measure(const VecX& angles);

  // A copy without collision pairs: the engine computes the pairs it needs
  // itself, and geometry data would otherwise hold solvers for every pair.
  static pinocchio::GeometryModel without_pairs(const pinocchio::GeometryModel& geometry);

  double diameter_here() const;

  pinocchio::Model model_;
  pinocchio::FrameAnchorConstraintModel weld_;
  pinocchio::GeometryModel geometry_;
  pinocchio::Data data_, measure_data_;
  pinocchio::FrameAnchorConstraintData weld_data_;
  pinocchio::GeometryData geometry_data_;
  int ee_frame_;
  double scale_;
  Settings s_;
  std::vector<int> joint_ids_, idx_q_, idx_v_;
  std::vector<bool> continuous_;
  std::unique_ptr<Capsules> capsules_;
  std::vector<int> active_, passive_;
  VecX low_, high_;
  Vec6 weights_;
  double raw_tolerance_ = 0.0, raw_ = 0.0, merit_ = 0.0;
  bool jacobians_fresh_ = false;
  VecX q_pin_, measure_q_;
  Mat6x jc_, de_, loop_, tangent_;
  std::unique_ptr<modes::Eliminator> eliminator_;
  std::vector<Mat6x> curvature_;  // dT/da_k of the home tangent, one per active joint
  bool curvature_known_ = false;
  double home_det_sign_ = 0.0, home_sigma_ = 0.0;  // sign of det J_p and sigma ratio at home
  Mat6 inverse_ = Mat6::Zero();  // the last finish()'s inverse of the normalised J_p ...
  double det_sign_ = 0.0;        // ... and the sign of its determinant
  Vec6 last_prediction_ = Vec6::Zero();  // the last solve_from_home's predicted start
  Eigen::Matrix<double, 6, Eigen::Dynamic> pin_jc_, pin_jee_;
  std::mutex mutex_;
};

}  // namespace lkm
