// Closed-loop dynamics: constrained forward dynamics, RK4 steps projected onto
// the closed set, and the inverse dynamics of closed rows. The derivation is
// in lkm_pin/analysis/dynamics.py; this is its compiled form.
//
// A Dynamics holds the loop's Pinocchio model in SI (the Python layer scales
// the loop model to metres), its data, the weld as a 6D RigidConstraintModel
// and the proximal settings of constraintDynamics. The functions below pair
// it with an Engine, whose Newton solve closes the loop and whose active set
// is the chart of the integration (its independent joints):
//
// * inverse_rows: per row of closed (q, qdot, qddot), the tree's inverse
//   dynamics tau_ID = rnea(q, qdot, qddot) reduced through the weld's
//   constraint Jacobian J_c = [J_a J_p]: lambda = J_p^-T tau_ID,p and
//   tau_a = tau_ID,a - J_a^T lambda (passive joints carry no torque), with the
//   weld wrench lambda turned to the fixed frame.
// * simulate: classical RK4 steps of all n joints (q, qdot), the accelerations
//   from Pinocchio's constraintDynamics under the torques on the torque columns,
//   held over each step (constant, or a callable of (t, q, v) called at
//   each closed state that starts a step, without the locks;
//   `constant` is then the start row's torques), each step's end projected onto the closed set: the
//   chart's passive joints closed by the engine's Newton (from the step's own
//   passive angles, O(h^5) away) and all rates from the chart's independent
//   ones (Eq. 10).
//   It returns after `steps` steps, or before a step when the chart's J_p has
//   sigma_min / sigma_max at most switch_below (the caller picks another
//   chart), or at a stop: a stage's J_p singular (at most singular_sigma), a
//   Newton solve that does not converge, a joint limit passed or, when
//   checked, two capsules touching. Rows hold the states after each step.

#pragma once

#include <functional>
#include <limits>
#include <mutex>
#include <vector>

#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <pinocchio/multibody.hpp>

#include "lkm/engine.hpp"
#include "lkm/fwd.hpp"
#include "lkm/results.hpp"

namespace lkm {

struct Dynamics {
  // model: the loop's tree in SI; weld: the closure as a 6D rigid
  // constraint; accuracy, mu, max_iterations: the proximal settings of
  // constraintDynamics. Throws std::invalid_argument for an empty model or
  // a weld outside it.
  Dynamics(const pinocchio::Model& model, const pinocchio::RigidConstraintModel& weld,
           double accuracy, double mu, int max_iterations);

  pinocchio::Model model_;
  pinocchio::Data data_;
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(pinocchio::RigidConstraintModel) models_;
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(pinocchio::RigidConstraintData) datas_;
  pinocchio::ProximalSettings settings_;
  VecX q_, v_, tau_;
  Eigen::MatrixXd jc_;
  std::mutex mutex_;
};

struct InverseRows {
  Eigen::VectorXi status;  // VelocityStatus per row (closure, regularity of J_p)
  VecX sigma, closure_norm;
  RowMatX torques;         // (m, n - 6) active torques [N m], the engine's active order
  RowMatX force, moment;   // (m, 3) the weld's wrench in the fixed frame [N], [N m]
};

enum class SimStatus {
  done = 0,
  chart = 1,
  singularity = 2,
  no_convergence = 3,
  joint_limit = 4,
  interference = 5
};

struct SimChunk {
  int rows = 0;  // steps taken (rows below)
  RowMatX Q, V, T;
  VecX kinetic, potential, closure;
  SimStatus status = SimStatus::done;
  double sigma = std::numeric_limits<double>::quiet_NaN();  // at the stop, or the chart's
  double value = 0.0;  // the unconverged solve's normalised error
  int joint = -1;      // the joint past its limit
  Clearance clearance;  // at an interference
};

// One stage's torques on every joint: constant, or from a callable (called
// with the engine and the dynamics unlocked).
struct TorqueLaw {
  std::vector<int> columns;  // loop indices of the actuated joints
  VecX constant;   // the torques, or with a law the torques of the chunk's first step
  // Empty, or law(t, q, v) -> one torque per column [N m].
  std::function<VecX(double, const VecX&, const VecX&)> law;
};

// Joint accelerations of the closed loop at (q, v, tau), loop order; under
// the engine's and the dynamics' locks.
VecX accelerations(Engine& e, Dynamics& d, const VecX& q, const VecX& v, const VecX& tau);

// Inverse dynamics of (m, n) closed rows (q, qdot, qddot); under both locks.
InverseRows inverse_rows(Engine& e, Dynamics& d, const RowMatX& Q, const RowMatX& V,
                         const RowMatX& A);

// Up to `steps` RK4 steps of length h from the closed state (q0, v0) at time
// t0 (see the top of this file); under both locks, released around the law.
SimChunk simulate(Engine& e, Dynamics& d, const VecX& q0, const VecX& v0, const TorqueLaw& torque,
                  double t0, double h, int steps, bool check_interference, double switch_below,
                  double singular_sigma, int stage_iterations);

}  // namespace lkm
