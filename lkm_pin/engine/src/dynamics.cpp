// Closed-loop dynamics (see lkm/dynamics.hpp).

#include "lkm/dynamics.hpp"

#include <stdexcept>

#include <Eigen/LU>

#include <pinocchio/algorithm/energy.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include "lkm/capsules.hpp"

namespace lkm {

Dynamics::Dynamics(const pinocchio::Model& model, const pinocchio::RigidConstraintModel& weld,
                   double accuracy, double mu, int max_iterations)
    : model_(model), data_(model_), settings_(accuracy, mu, max_iterations) {
  if (model.nv <= 0) throw std::invalid_argument("an empty model");
  if (weld.joint1_id >= model.njoints || weld.joint2_id >= model.njoints)
    throw std::invalid_argument("the weld names joints outside the model");
  models_.push_back(weld);
  datas_.push_back(pinocchio::RigidConstraintData(weld));
  pinocchio::initConstraintDynamics(model_, data_, models_, datas_);
  q_ = pinocchio::neutral(model_);
  v_ = VecX::Zero(model_.nv);
  tau_ = VecX::Zero(model_.nv);
  jc_ = Eigen::MatrixXd::Zero(6, model_.nv);
}

namespace {

// The (q, v, tau) of loop-order vectors in Pinocchio's order, on the dynamics' buffers.
void load_state(const Engine& e, Dynamics& d, const VecX& angles, const VecX& rates,
                       const VecX& torques) {
  e.to_pinocchio(angles, d.q_);
  for (int i = 0; i < e.n(); ++i) {
    d.v_[e.idx_v_[i]] = rates[i];
    d.tau_[e.idx_v_[i]] = torques[i];
  }
}

// Joint accelerations of the closed loop, loop order.
VecX accelerations_here(const Engine& e, Dynamics& d, const VecX& angles, const VecX& rates,
                               const VecX& torques) {
  load_state(e, d, angles, rates, torques);
  pinocchio::constraintDynamics(d.model_, d.data_, d.q_, d.v_, d.tau_, d.models_, d.datas_,
                                d.settings_);
  VecX out(e.n());
  for (int i = 0; i < e.n(); ++i) out[i] = d.data_.ddq[e.idx_v_[i]];
  return out;
}

// The weld's constraint Jacobian at the loaded q, loop order [m, rad].
Mat6x constraint_jacobian_here(const Engine& e, Dynamics& d) {
  pinocchio::computeJointJacobians(d.model_, d.data_, d.q_);
  d.models_[0].calc(d.model_, d.data_, d.datas_[0]);
  d.jc_.setZero();
  pinocchio::getConstraintJacobian(d.model_, d.data_, d.models_[0], d.datas_[0], d.jc_);
  Mat6x out(6, e.n());
  for (int i = 0; i < e.n(); ++i) out.col(i) = d.jc_.col(e.idx_v_[i]);
  return out;
}

InverseRows inverse_rows_locked(Engine& e, Dynamics& d, const RowMatX& Q, const RowMatX& V,
                                const RowMatX& A) {
  const int n = e.n();
  if (Q.cols() != n || V.cols() != n || A.cols() != n || V.rows() != Q.rows() ||
      A.rows() != Q.rows() || !Q.allFinite() || !V.allFinite() || !A.allFinite())
    throw std::invalid_argument("(m, n) finite configurations, rates and accelerations are needed");
  const Eigen::Index m = Q.rows();
  const int na = int(e.active_.size());
  InverseRows out;
  out.status = Eigen::VectorXi::Zero(m);
  out.sigma = VecX::Zero(m);
  out.closure_norm = VecX::Zero(m);
  out.torques = RowMatX::Constant(m, na, std::numeric_limits<double>::quiet_NaN());
  out.force = RowMatX::Constant(m, 3, std::numeric_limits<double>::quiet_NaN());
  out.moment = RowMatX::Constant(m, 3, std::numeric_limits<double>::quiet_NaN());
  VecX rates(n), tau_id(n);
  const VecX zero = VecX::Zero(na);
  for (Eigen::Index t = 0; t < m; ++t) {
    const VecX q = Q.row(t).transpose();
    e.evaluate(q);
    out.closure_norm[t] = e.normalised_error_here();
    out.sigma[t] = e.rates_here(zero, rates);
    const VelocityStatus status = e.status_of(out.closure_norm[t], out.sigma[t], rates);
    out.status[t] = int(status);
    if (status != VelocityStatus::ok) continue;
    load_state(e, d, q, V.row(t).transpose(), VecX::Zero(n));
    VecX a_pin = VecX::Zero(d.model_.nv);
    for (int i = 0; i < n; ++i) a_pin[e.idx_v_[i]] = A(t, i);
    const VecX& tau = pinocchio::rnea(d.model_, d.data_, d.q_, d.v_, a_pin);
    for (int i = 0; i < n; ++i) tau_id[i] = tau[e.idx_v_[i]];
    const Mat6x J = constraint_jacobian_here(e, d);
    Mat6 jp;
    Vec6 tau_p;
    for (int k = 0; k < 6; ++k) {
      jp.col(k) = J.col(e.passive_[k]);
      tau_p[k] = tau_id[e.passive_[k]];
    }
    const Vec6 lambda = Eigen::PartialPivLU<Mat6>(jp.transpose()).solve(tau_p);
    for (int k = 0; k < na; ++k)
      out.torques(t, k) = tau_id[e.active_[k]] - J.col(e.active_[k]).dot(lambda);
    const Eigen::Matrix3d R = d.datas_[0].oMc1.rotation();
    out.force.row(t) = (R * lambda.head<3>()).transpose();
    out.moment.row(t) = (R * lambda.tail<3>()).transpose();
  }
  return out;
}

struct Simulation {
  Engine& e;
  Dynamics& d;
  const TorqueLaw& torque;
  std::unique_lock<std::mutex> engine_lock, dynamics_lock;

  Simulation(Engine& engine, Dynamics& dynamics, const TorqueLaw& law)
      : e(engine), d(dynamics), torque(law), engine_lock(e.mutex_), dynamics_lock(d.mutex_) {}

  VecX torques(double t, const VecX& q, const VecX& v) {
    VecX full = VecX::Zero(e.n());
    VecX values = torque.constant;
    if (torque.law) {
      struct Relock {  // the locks are taken again however the law returns
        Simulation& s;
        ~Relock() {
          s.engine_lock.lock();
          s.dynamics_lock.lock();
        }
      };
      engine_lock.unlock();
      dynamics_lock.unlock();
      {
        Relock relock{*this};
        values = torque.law(t, q, v);
      }
      if (values.size() != int(torque.columns.size()) || !values.allFinite())
        throw std::invalid_argument("the torque law must return one finite torque per active joint");
    }
    for (std::size_t k = 0; k < torque.columns.size(); ++k) full[torque.columns[k]] = values[k];
    return full;
  }
};

SimChunk simulate_chunk(Engine& e, Dynamics& d, const VecX& q0, const VecX& v0,
                               const TorqueLaw& torque, double t0, double h, int steps,
                               bool check_interference, double switch_below, double singular_sigma,
                               int stage_iterations) {
  const int n = e.n();
  e.check(q0);
  if (v0.size() != n || !v0.allFinite()) throw std::invalid_argument("n finite start rates are needed");
  if (!(h > 0.0) || steps < 0) throw std::invalid_argument("a positive step and steps >= 0 are needed");
  const int na = int(e.active_.size());
  SimChunk out;
  out.Q.resize(steps, n), out.V.resize(steps, n), out.T.resize(steps, torque.columns.size());
  out.kinetic.resize(steps), out.potential.resize(steps), out.closure.resize(steps);
  Simulation sim(e, d, torque);
  VecX q = q0, v = v0, rates(n);
  auto independent = [&](const VecX& full) {
    VecX x(na);
    for (int k = 0; k < na; ++k) x[k] = full[e.active_[k]];
    return x;
  };
  // Closes the loop at independent angles x from a guess; false (status set) if not.
  auto close = [&](const VecX& x, const VecX& guess, VecX& closed) {
    SolveResult r = e.solve_from(x, guess, stage_iterations);
    if (!r.converged()) {
      out.status = SimStatus::no_convergence;
      out.value = r.normalised_error;
      out.sigma = r.sigma_bound;
      return false;
    }
    closed = r.angles;
    return true;
  };
  // All rates at the configuration just closed or evaluated, and the chart's
  // sigma; false at a singular J_p.
  auto all_rates = [&](const VecX& vx, VecX& full, double& sigma) {
    sigma = e.rates_here(vx, full);
    if (!(sigma > singular_sigma) || !full.allFinite()) {
      out.status = SimStatus::singularity;
      out.sigma = sigma;
      return false;
    }
    return true;
  };
  // The torques of the first step: the start row's, which the caller has (the law is
  // called once per step, at the closed state that starts it, and held over the step).
  VecX tau = VecX::Zero(n);
  for (std::size_t k = 0; k < torque.columns.size(); ++k) tau[torque.columns[k]] = torque.constant[k];
  // sigma of the chart's J_p at the start of the step (the previous step's projection's).
  e.evaluate(q);
  double sigma = e.rates_here(independent(v), rates);
  for (int step = 0; step < steps; ++step) {
    const double t = t0 + step * h;
    if (!(sigma > switch_below)) {
      out.status = sigma > singular_sigma ? SimStatus::chart : SimStatus::singularity;
      out.sigma = sigma;
      break;
    }
    // RK4 on all n joints: the equations of motion are an ODE off the closed set
    // too (J_c qdd = -Jdot_c qd keeps J_c qd constant), the stages leave it by
    // O(h^2) and the step's end by O(h^5) ...
    const VecX a1 = accelerations_here(e, d, q, v, tau);
    const VecX q2 = q + 0.5 * h * v, v2 = v + 0.5 * h * a1;
    const VecX a2 = accelerations_here(e, d, q2, v2, tau);
    const VecX q3 = q + 0.5 * h * v2, v3 = v + 0.5 * h * a2;
    const VecX a3 = accelerations_here(e, d, q3, v3, tau);
    const VecX q4 = q + h * v3, v4 = v + h * a3;
    const VecX a4 = accelerations_here(e, d, q4, v4, tau);
    const VecX q_step = q + h / 6.0 * (v + 2.0 * v2 + 2.0 * v3 + v4);
    const VecX v_step = v + h / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
    // ... then projected onto the closed set: the chart's passives by Newton, and
    // the rates onto the loop's tangent space from the chart's independent rates.
    VecX q_new, v_new(n);
    if (!close(independent(q_step), q_step, q_new)) break;
    if (!all_rates(independent(v_step), v_new, sigma)) break;
    const double norm = e.normalised_error_here();
    for (int i = 0; i < n; ++i) {
      if (q_new[i] < e.low_[i] || q_new[i] > e.high_[i]) {
        out.status = SimStatus::joint_limit;
        out.joint = i;
        break;
      }
    }
    if (out.status != SimStatus::done) break;
    if (check_interference) {
      const Clearance c = e.measure(q_new);
      if (!(c.distance > 0.0)) {
        out.status = SimStatus::interference;
        out.clearance = c;
        break;
      }
    }
    tau = sim.torques(t + h, q_new, v_new);
    load_state(e, d, q_new, v_new, tau);
    out.kinetic[step] = pinocchio::computeKineticEnergy(d.model_, d.data_, d.q_, d.v_);
    out.potential[step] = pinocchio::computePotentialEnergy(d.model_, d.data_, d.q_);
    out.Q.row(step) = q_new.transpose();
    out.V.row(step) = v_new.transpose();
    VecX applied(torque.columns.size());
    for (std::size_t k = 0; k < torque.columns.size(); ++k) applied[k] = tau[torque.columns[k]];
    out.T.row(step) = applied.transpose();
    out.closure[step] = norm;
    out.rows = step + 1;
    q.swap(q_new);
    v.swap(v_new);
  }
  const int r = out.rows;
  out.Q.conservativeResize(r, n), out.V.conservativeResize(r, n);
  out.T.conservativeResize(r, torque.columns.size());
  out.kinetic.conservativeResize(r), out.potential.conservativeResize(r);
  out.closure.conservativeResize(r);
  return out;
}

}  // namespace

VecX accelerations(Engine& e, Dynamics& d, const VecX& q, const VecX& v, const VecX& tau) {
  e.check(q);
  if (v.size() != e.n() || tau.size() != e.n() || !v.allFinite() || !tau.allFinite())
    throw std::invalid_argument("n finite rates and torques are needed");
  if (d.model_.nv != e.model_.nv) throw std::invalid_argument("dynamics of another model");
  Engine::Lock lock(e);
  std::lock_guard<std::mutex> guard(d.mutex_);
  return accelerations_here(e, d, q, v, tau);
}

InverseRows inverse_rows(Engine& e, Dynamics& d, const RowMatX& Q, const RowMatX& V,
                         const RowMatX& A) {
  if (d.model_.nv != e.model_.nv) throw std::invalid_argument("dynamics of another model");
  Engine::Lock lock(e);
  std::lock_guard<std::mutex> guard(d.mutex_);
  return inverse_rows_locked(e, d, Q, V, A);
}

SimChunk simulate(Engine& e, Dynamics& d, const VecX& q0, const VecX& v0, const TorqueLaw& torque,
                  double t0, double h, int steps, bool check_interference, double switch_below,
                  double singular_sigma, int stage_iterations) {
  if (d.model_.nv != e.model_.nv) throw std::invalid_argument("dynamics of another model");
  for (const int i : torque.columns)
    if (i < 0 || i >= e.n()) throw std::invalid_argument("no such torque column");
  if (torque.constant.size() != int(torque.columns.size()) || !torque.constant.allFinite())
    throw std::invalid_argument("one finite constant torque per torque column is needed");
  return simulate_chunk(e, d, q0, v0, torque, t0, h, steps, check_interference, switch_below,
                        singular_sigma, stage_iterations);
}

}  // namespace lkm
