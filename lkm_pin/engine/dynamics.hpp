// Closed-loop dynamics of lkm-pin, included by _engine.cpp after the Engine,
// the Tracker and the branch solve, inside namespace lkm. The derivation is in
// lkm_pin/analysis/dynamics.py; this is its compiled form.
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
//   held over each step (constant, or a Python callable of (t, q, v) called at
//   each closed state that starts a step, with the GIL and without the locks;
//   `constant` is then the start row's torques), each step's end projected onto the closed set: the
//   chart's passive joints closed by the engine's Newton (from the step's own
//   passive angles, O(h^5) away) and all rates from the chart's independent
//   ones (Eq. 10).
//   It returns after `steps` steps, or before a step when the chart's J_p has
//   sigma_min / sigma_max at most switch_below (the caller picks another
//   chart), or at a stop: a stage's J_p singular (at most singular_sigma), a
//   Newton solve that does not converge, a joint limit passed or, when
//   checked, two capsules touching. Rows hold the states after each step.

// Its Pinocchio headers (constrained-dynamics, energy, rnea) are included at
// the top of _engine.cpp, outside the namespace.

struct Dynamics {
  Dynamics(const pinocchio::Model& model, const pinocchio::RigidConstraintModel& weld,
           double accuracy, double mu, int max_iterations)
      : model_(model), data_(model_), settings_(accuracy, mu, max_iterations) {
    models_.push_back(weld);
    datas_.push_back(pinocchio::RigidConstraintData(weld));
    pinocchio::initConstraintDynamics(model_, data_, models_, datas_);
    q_ = pinocchio::neutral(model_);
    v_ = VecX::Zero(model_.nv);
    tau_ = VecX::Zero(model_.nv);
    jc_ = Eigen::MatrixXd::Zero(6, model_.nv);
  }

  pinocchio::Model model_;
  pinocchio::Data data_;
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(pinocchio::RigidConstraintModel) models_;
  PINOCCHIO_STD_VECTOR_WITH_EIGEN_ALLOCATOR(pinocchio::RigidConstraintData) datas_;
  pinocchio::ProximalSettings settings_;
  VecX q_, v_, tau_;
  Eigen::MatrixXd jc_;
  std::mutex mutex_;
};

// The (q, v, tau) of loop-order vectors in Pinocchio's order, on the dynamics' buffers.
inline void load_state(const Engine& e, Dynamics& d, const VecX& angles, const VecX& rates,
                       const VecX& torques) {
  e.to_pinocchio(angles, d.q_);
  for (int i = 0; i < e.n(); ++i) {
    d.v_[e.idx_v_[i]] = rates[i];
    d.tau_[e.idx_v_[i]] = torques[i];
  }
}

// Joint accelerations of the closed loop, loop order.
inline VecX accelerations_here(const Engine& e, Dynamics& d, const VecX& angles, const VecX& rates,
                               const VecX& torques) {
  load_state(e, d, angles, rates, torques);
  pinocchio::constraintDynamics(d.model_, d.data_, d.q_, d.v_, d.tau_, d.models_, d.datas_,
                                d.settings_);
  VecX out(e.n());
  for (int i = 0; i < e.n(); ++i) out[i] = d.data_.ddq[e.idx_v_[i]];
  return out;
}

// The weld's constraint Jacobian at the loaded q, loop order [m, rad].
inline Mat6x constraint_jacobian_here(const Engine& e, Dynamics& d) {
  pinocchio::computeJointJacobians(d.model_, d.data_, d.q_);
  d.models_[0].calc(d.model_, d.data_, d.datas_[0]);
  d.jc_.setZero();
  pinocchio::getConstraintJacobian(d.model_, d.data_, d.models_[0], d.datas_[0], d.jc_);
  Mat6x out(6, e.n());
  for (int i = 0; i < e.n(); ++i) out.col(i) = d.jc_.col(e.idx_v_[i]);
  return out;
}

struct InverseRows {
  Eigen::VectorXi status;  // VelocityStatus per row (closure, regularity of J_p)
  VecX sigma, closure_norm;
  RowMatX torques;         // (m, n - 6) active torques [N m], the engine's active order
  RowMatX force, moment;   // (m, 3) the weld's wrench in the fixed frame [N], [N m]
};

inline InverseRows inverse_rows(Engine& e, Dynamics& d, const RowMatX& Q, const RowMatX& V,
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
  Engine::Lock lock(e);
  std::lock_guard<std::mutex> guard(d.mutex_);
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

// One stage's torques on every joint: constant, or from the callable (GIL held,
// engine and dynamics unlocked by the caller).
struct TorqueLaw {
  std::vector<int> columns;  // loop indices of the actuated joints
  VecX constant;   // the torques, or with a law the torques of the chunk's first step
  bp::object law;  // None, or law(t, q, v) -> (na,) float array, checked by the Python layer
};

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
    if (!torque.law.is_none()) {
      engine_lock.unlock();
      dynamics_lock.unlock();
      {
        PyGILState_STATE state = PyGILState_Ensure();
        try {
          bp::object result = torque.law(t, q, v);
          values = bp::extract<VecX>(result)();
        } catch (...) {
          PyGILState_Release(state);
          engine_lock.lock();
          dynamics_lock.lock();
          throw;
        }
        PyGILState_Release(state);
      }
      engine_lock.lock();
      dynamics_lock.lock();
      if (values.size() != int(torque.columns.size()) || !values.allFinite())
        throw std::invalid_argument("the torque law must return one finite torque per active joint");
    }
    for (std::size_t k = 0; k < torque.columns.size(); ++k) full[torque.columns[k]] = values[k];
    return full;
  }
};

inline SimChunk simulate_chunk(Engine& e, Dynamics& d, const VecX& q0, const VecX& v0,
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
  ReleaseGIL released;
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

// Bindings -------------------------------------------------------------------

std::shared_ptr<Dynamics> make_dynamics(const pinocchio::Model& model,
                                        const pinocchio::RigidConstraintModel& weld,
                                        double accuracy, double mu, int max_iterations) {
  if (model.nv <= 0) throw std::invalid_argument("an empty model");
  if (weld.joint1_id >= model.njoints || weld.joint2_id >= model.njoints)
    throw std::invalid_argument("the weld names joints outside the model");
  return std::make_shared<Dynamics>(model, weld, accuracy, mu, max_iterations);
}

SimChunk engine_simulate(Engine& e, Dynamics& d, const VecX& q0, const VecX& v0,
                         const bp::object& columns, const VecX& constant, const bp::object& law,
                         double t0, double h, int steps, bool check_interference,
                         double switch_below, double singular_sigma, int stage_iterations) {
  if (d.model_.nv != e.model_.nv) throw std::invalid_argument("dynamics of another model");
  TorqueLaw torque;
  for (Eigen::Index k = 0; k < bp::len(columns); ++k) {
    const int i = bp::extract<int>(columns[k]);
    if (i < 0 || i >= e.n()) throw std::invalid_argument("no such torque column");
    torque.columns.push_back(i);
  }
  if (constant.size() != int(torque.columns.size()) || !constant.allFinite())
    throw std::invalid_argument("one finite constant torque per torque column is needed");
  torque.constant = constant;
  torque.law = law;
  return simulate_chunk(e, d, q0, v0, torque, t0, h, steps, check_interference, switch_below,
                        singular_sigma, stage_iterations);
}

InverseRows engine_inverse_rows(Engine& e, Dynamics& d, const RowMatX& Q, const RowMatX& V,
                                const RowMatX& A) {
  if (d.model_.nv != e.model_.nv) throw std::invalid_argument("dynamics of another model");
  return inverse_rows(e, d, Q, V, A);
}

VecX dynamics_accelerations(Engine& e, Dynamics& d, const VecX& q, const VecX& v,
                            const VecX& tau) {
  e.check(q);
  if (v.size() != e.n() || tau.size() != e.n() || !v.allFinite() || !tau.allFinite())
    throw std::invalid_argument("n finite rates and torques are needed");
  Engine::Lock lock(e);
  std::lock_guard<std::mutex> guard(d.mutex_);
  return accelerations_here(e, d, q, v, tau);
}

#define SIM_ARRAY(type, name) .add_property(#name, bp::make_getter(&type::name, bp::return_value_policy<bp::return_by_value>()))

void bind_dynamics() {
  bp::class_<Dynamics, std::shared_ptr<Dynamics>, boost::noncopyable>(
      "Dynamics", "The loop's SI model, data and weld constraint for constrained dynamics.",
      bp::no_init)
      .def("__init__", bp::make_constructor(&make_dynamics, bp::default_call_policies(),
                                            (bp::arg("model"), bp::arg("weld"), bp::arg("accuracy"),
                                             bp::arg("mu"), bp::arg("max_iterations"))));
  bp::enum_<SimStatus>("SimStatus")
      .value("DONE", SimStatus::done)
      .value("CHART", SimStatus::chart)
      .value("SINGULARITY", SimStatus::singularity)
      .value("NO_CONVERGENCE", SimStatus::no_convergence)
      .value("JOINT_LIMIT", SimStatus::joint_limit)
      .value("INTERFERENCE", SimStatus::interference);
  bp::class_<SimChunk>("SimChunk", bp::no_init)
      .def_readonly("rows", &SimChunk::rows)
      SIM_ARRAY(SimChunk, Q) SIM_ARRAY(SimChunk, V) SIM_ARRAY(SimChunk, T)
      SIM_ARRAY(SimChunk, kinetic) SIM_ARRAY(SimChunk, potential) SIM_ARRAY(SimChunk, closure)
      SIM_ARRAY(SimChunk, clearance)
      .def_readonly("status", &SimChunk::status)
      .def_readonly("sigma", &SimChunk::sigma)
      .def_readonly("value", &SimChunk::value)
      .def_readonly("joint", &SimChunk::joint);
  bp::class_<InverseRows>("InverseRows", bp::no_init)
      SIM_ARRAY(InverseRows, status) SIM_ARRAY(InverseRows, sigma)
      SIM_ARRAY(InverseRows, closure_norm) SIM_ARRAY(InverseRows, torques)
      SIM_ARRAY(InverseRows, force) SIM_ARRAY(InverseRows, moment);
}

#undef SIM_ARRAY
