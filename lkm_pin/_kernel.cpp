// Compiled inner loops of lkm_pin.closure: the damped Newton closure solve and
// the path tracker, on Pinocchio's own C++ kinematics, constraint and SE(3)
// log (header-only use of the same Pinocchio release as the Python package).
//
// The algorithms are line-for-line those of lkm_pin/closure.py (the Python
// reference implementation, which the tests run side by side with this one);
// only the interpreter overhead is gone. The interface is plain C (ctypes,
// see lkm_pin/kernel.py): numbers in, numbers out, no Python objects.
//
// Conventions: configurations are Pinocchio's (nq, cos/sin pairs for
// continuous joints); "loop" vectors are in the knot's joint order; passive
// and active columns are Pinocchio velocity indices listed in loop order.

#include <Python.h>

#include <cmath>
#include <exception>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/LU>
#include <Eigen/SVD>

#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/constraints.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/spatial.hpp>

#define LKM_KERNEL_VERSION 2

namespace {

using pinocchio::SE3;
typedef Eigen::Matrix<double, 6, 1> Vec6;
typedef Eigen::Matrix<double, 6, 6> Mat6;
typedef Eigen::Matrix<double, 6, Eigen::Dynamic> Mat6x;
typedef Eigen::VectorXd VecX;

// Constants shared with lkm_pin/closure.py (passed in, see kernel.py).
struct Settings {
  double raw_tolerance, tolerance, armijo, min_step;
  int corrector_iterations, chord_iterations;
  double chord_contraction, max_joint_step, reach_safety, remeasure_turn, predicted_share;
  int max_halvings;
  double track_singular_tolerance, near_singular, correction_ratio, absolute_step;
};

SE3 se3_from(const double* a) {  // 9 row-major rotation entries, then 3 translation
  Eigen::Matrix3d R;
  R << a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8];
  return SE3(R, Eigen::Vector3d(a[9], a[10], a[11]));
}

struct Problem {
  pinocchio::Model model;
  pinocchio::Data data;
  pinocchio::FrameAnchorConstraintModel cm;
  pinocchio::FrameAnchorConstraintData cd;
  std::vector<int> passive, active;  // velocity columns, loop order
  std::vector<int> joint_ids;        // Pinocchio joint of each loop joint
  Vec6 weights;                      // (lin / L; ang)
  Settings s;
  Mat6x jc, de;                      // constraint Jacobian, derivative of the error
  VecX step;
  double raw = 0.0, merit = 0.0;
  // Buffers bound by lkm_problem_bind (owned by kernel.py).
  const double* home = nullptr;
  double *actives = nullptr, *q = nullptr, *angles = nullptr, *matrix = nullptr, *info = nullptr;
  std::vector<int> passive_loop, active_loop;

  Mat6x home_tangent;  // d q_p / d q_a at home (6 x na), empty if J_p is singular there
  bool home_tangent_known = false;

  // Kinematics, joint Jacobians and the constraint's position error at q (the
  // placement part of FrameAnchorConstraintModel::calc, whose velocity and
  // acceleration parts are not needed); both error norms.
  void evaluate(const VecX& q) {
    pinocchio::computeJointJacobians(model, data, q);
    cd.oMc1 = cm.joint1_id > 0 ? SE3(data.oMi[cm.joint1_id] * cm.joint1_placement) : cm.joint1_placement;
    cd.oMc2 = cm.joint2_id > 0 ? SE3(data.oMi[cm.joint2_id] * cm.joint2_placement) : cm.joint2_placement;
    cd.c1Mc2 = cd.oMc1.actInv(cd.oMc2);
    cd.constraint_position_error = pinocchio::log6(cd.c1Mc2).toVector();
    const Vec6 e = cd.constraint_position_error;
    raw = std::sqrt(e.dot(e));
    const Vec6 we = weights.cwiseProduct(e);
    merit = std::sqrt(we.dot(we));
  }
  Vec6 error() const { return cd.constraint_position_error; }
  bool converged() const { return raw <= s.raw_tolerance && merit <= s.tolerance; }
  bool converged(double r, double m) const { return r <= s.raw_tolerance && m <= s.tolerance; }

  // d e / d q (6 x nv) after evaluate: Jlog6((c1Mc2)^-1) J_c.
  const Mat6x& derivative() {
    jc.setZero();
    cm.jacobian(model, data, cd, jc);
    Mat6 jlog;
    pinocchio::Jlog6(cd.c1Mc2.inverse(), jlog);
    de.noalias() = jlog * jc;
    return de;
  }
  Mat6x columns(const Mat6x& m, const std::vector<int>& cols) const {
    Mat6x out(6, cols.size());
    for (size_t k = 0; k < cols.size(); ++k) out.col(k) = m.col(cols[k]);
    return out;
  }
  Mat6 passive_columns(const Mat6x& m) const {
    Mat6 out;
    for (int k = 0; k < 6; ++k) out.col(k) = m.col(passive[k]);
    return out;
  }
  // The paper's normalised J_p (up to sign and row swap) from d e / d q_p.
  Mat6 paper_passive(const Mat6& jp) const {
    return weights.asDiagonal() * (cd.oMc1.toActionMatrix() * jp);
  }
  // The home tangent (closure.py: ClosureProblem.home_tangent).
  const Mat6x& tangent_at_home(const VecX& home) {
    if (!home_tangent_known) {
      evaluate(home);
      const Mat6x& d = derivative();
      Eigen::FullPivLU<Mat6> lu(passive_columns(d));
      home_tangent = lu.isInvertible() ? Mat6x(-lu.solve(columns(d, active))) : Mat6x(6, 0);
      home_tangent_known = true;
    }
    return home_tangent;
  }
  VecX integrate(const VecX& q, const Vec6& d_passive, const VecX* d_active) {
    step.setZero();
    for (int k = 0; k < 6; ++k) step[passive[k]] = d_passive[k];
    if (d_active)
      for (size_t k = 0; k < active.size(); ++k) step[active[k]] = (*d_active)[k];
    VecX out(model.nq);
    pinocchio::integrate(model, q, step, out);
    return out;
  }
};

double sigma_ratio(const Mat6& m) {
  Eigen::JacobiSVD<Mat6> svd(m);
  const Vec6 s = svd.singularValues();
  return s[0] > 0.0 ? s[5] / s[0] : 0.0;
}

// Damped Newton on the passive joints (closure.py: _newton). q and the loop
// angles are updated together; returns the iterations, or -1 - iterations
// when no step fraction down to min_step reduces the error. The data hold
// the kinematics of the returned iterate.
int newton(Problem& p, VecX& q, double* angles, const std::vector<int>& passive_loop,
           int max_iterations, bool evaluated) {
  if (!evaluated) p.evaluate(q);
  int iterations = 0;
  while (!p.converged() && iterations < max_iterations) {
    const Mat6 jp = p.passive_columns(p.derivative());
    const Vec6 step = Eigen::FullPivLU<Mat6>(jp).solve(-p.error());
    const double raw = p.raw, merit = p.merit;
    double alpha = 1.0;
    VecX trial;
    while (true) {
      const Vec6 part = alpha == 1.0 ? step : Vec6(alpha * step);
      trial = p.integrate(q, part, nullptr);
      p.evaluate(trial);
      if (p.merit <= (1.0 - p.s.armijo * alpha) * merit) break;  // false for nan
      alpha *= 0.5;
      if (alpha < p.s.min_step) {
        p.evaluate(q);
        p.raw = raw, p.merit = merit;
        return -1 - iterations;
      }
    }
    q = trial;
    for (int k = 0; k < 6; ++k) angles[passive_loop[k]] += alpha == 1.0 ? step[k] : alpha * step[k];
    ++iterations;
  }
  return iterations;
}

// Path tracker (closure.py: _Tracker). Reason codes and their numbers are
// turned into messages by kernel.py.
enum Reason {
  OK = 0,
  SINGULAR_SIGMA = 1,  // sigma
  SINGULAR_DET = 2,    // sigma
  INTERFERENCE = 3,
  CORRECTOR = 4,       // raw error
  LIMITS = 5,          // joint (loop index), value
  JOINT_STEP = 6,      // largest turn
  BRANCH = 7,          // correction size
  NEAR_SINGULAR = 8,   // sigma, then the inner reason
  CALLBACK_FAILED = 9, // the clearance callback raised (kernel.py re-raises it)
  FAILED = 10,         // a C++ exception (its message: lkm_last_error)
};

// Thrown when the clearance callback reports failure (a non-finite value).
struct CallbackFailed {};

// The message of the last C++ exception caught at the C interface, per thread.
thread_local std::string last_error;

typedef double (*ClearanceFn)(const double* q_pin);

struct Outcome {
  int code = OK;
  double a = 0.0, b = 0.0;
  explicit operator bool() const { return code != OK; }
};

struct Tracker {
  Problem& p;
  int n;
  std::vector<int> passive_loop, active_loop;
  VecX q;
  VecX angles;
  VecX low, high;
  bool check_interference;
  ClearanceFn clearance_fn;
  double clearance, since = 0.0;  // measured clearance, sum |dq| since it was measured
  double diameter, turned = 0.0, margin;
  Mat6x J;
  Mat6x Ja;
  Eigen::FullPivLU<Mat6> lu;
  Mat6 reference;
  double s_max = 0.0, s_min = 0.0, sigma = 0.0, det_sign = 0.0;

  Tracker(Problem& problem, const double* q_pin, const double* q_loop, const double* lo,
          const double* hi, bool interference, ClearanceFn fn, double clear, double diam,
          double margin_)
      : p(problem), n(int(problem.joint_ids.size())), q(Eigen::Map<const VecX>(q_pin, problem.model.nq)),
        angles(Eigen::Map<const VecX>(q_loop, n)), low(Eigen::Map<const VecX>(lo, n)),
        high(Eigen::Map<const VecX>(hi, n)), check_interference(interference), clearance_fn(fn),
        clearance(clear), diameter(diam), margin(margin_) {
    p.evaluate(q);
    refresh();
    set_reference(p.paper_passive(p.passive_columns(J)));
    det_sign = lu.determinant() > 0 ? 1.0 : (lu.determinant() < 0 ? -1.0 : 0.0);
  }

  void refresh() {
    J = p.derivative();
    Ja = p.columns(J, p.active);
    lu.compute(p.passive_columns(J));
  }
  void set_reference(const Mat6& jp) {
    Eigen::JacobiSVD<Mat6> svd(jp);
    const Vec6 s = svd.singularValues();
    reference = jp, s_max = s[0], s_min = s[5];
    sigma = s_min / s_max;
  }
  double reach() const { return p.s.reach_safety * diameter * (1.0 + 2.0 * turned); }
  double exact_sigma() {
    p.evaluate(q);
    return sigma_ratio(p.paper_passive(p.passive_columns(J)));
  }
  void measure() {  // clearance at the current configuration (kinematics not needed here)
    clearance = clearance_fn(q.data());
    if (!std::isfinite(clearance)) throw CallbackFailed();
    since = 0.0;
  }
  // Whether links could touch within `motion` more sum |dq| from here (re-measuring the
  // clearance first if the one on record is older than this configuration).
  bool may_touch(double motion, double share) {
    if (reach() * (since + motion) < share * clearance) return false;
    if (since > 0.0) {
      measure();
      return reach() * motion >= share * clearance;
    }
    return true;
  }

  Outcome advance(const VecX& target) {
    const int na = int(active_loop.size());
    VecX start(na);
    for (int k = 0; k < na; ++k) start[k] = angles[active_loop[k]];
    double done = 0.0, piece = 1.0;
    while (true) {
      const VecX goal = done + piece >= 1.0 ? target : VecX(start + (done + piece) * (target - start));
      const Outcome outcome = step(goal);
      if (!outcome) {
        done += piece;
        if (done >= 1.0) return outcome;
        piece = std::min(2.0 * piece, 1.0 - done);
        continue;
      }
      if (outcome.code == SINGULAR_SIGMA || outcome.code == SINGULAR_DET) return outcome;
      if (outcome.code == INTERFERENCE && clearance < margin) return outcome;
      piece /= 2.0;
      if (piece < std::pow(0.5, p.s.max_halvings)) {
        if (outcome.code == INTERFERENCE || outcome.code == LIMITS) return outcome;
        const double s = exact_sigma();
        if (s < p.s.near_singular * p.s.track_singular_tolerance) {
          Outcome near;
          near.code = NEAR_SINGULAR * 100 + outcome.code;
          near.a = s, near.b = outcome.a;
          return near;
        }
        return outcome;
      }
    }
  }

  Outcome step(const VecX& goal) {
    Outcome out;
    const int na = int(active_loop.size());
    VecX d_active(na);
    for (int k = 0; k < na; ++k) d_active[k] = goal[k] - angles[active_loop[k]];
    const Vec6 predicted = -lu.solve(Ja * d_active);
    if (check_interference &&
        may_touch(predicted.cwiseAbs().sum() + d_active.cwiseAbs().sum(), p.s.predicted_share)) {
      out.code = INTERFERENCE;
      return out;
    }
    VecX qn = p.integrate(q, predicted, &d_active);
    p.evaluate(qn);
    Vec6 moved = predicted;
    double raw = p.raw, merit = p.merit;
    for (int i = 0; i < p.s.chord_iterations; ++i) {
      if (p.converged(raw, merit)) break;
      const Vec6 correction = -lu.solve(p.error());
      VecX trial = p.integrate(qn, correction, nullptr);
      p.evaluate(trial);
      if (!(p.merit <= p.s.chord_contraction * merit)) break;
      qn = trial, raw = p.raw, merit = p.merit;
      moved += correction;
    }
    VecX an = angles;
    for (int k = 0; k < na; ++k) an[active_loop[k]] = goal[k];
    for (int k = 0; k < 6; ++k) an[passive_loop[k]] += moved[k];
    if (!p.converged(raw, merit)) {
      p.evaluate(qn);
      newton(p, qn, an.data(), passive_loop, p.s.corrector_iterations, true);
      if (!p.converged()) {
        out.code = CORRECTOR, out.a = p.raw;
        return out;
      }
    }
    for (int i = 0; i < n; ++i) {
      if (an[i] < low[i] || an[i] > high[i]) {
        out.code = LIMITS, out.a = i, out.b = an[i];
        return out;
      }
    }
    const VecX motion = (an - angles).cwiseAbs();
    if (motion.maxCoeff() > p.s.max_joint_step) {
      out.code = JOINT_STEP, out.a = motion.maxCoeff();
      return out;
    }
    const double moved_sum = motion.sum();
    if (check_interference && may_touch(moved_sum, 1.0)) {
      out.code = INTERFERENCE;
      return out;
    }
    double correction_size = 0.0;
    for (int k = 0; k < 6; ++k)
      correction_size = std::max(
          correction_size, std::abs(an[passive_loop[k]] - angles[passive_loop[k]] - predicted[k]));
    const double allowed = p.s.correction_ratio * predicted.cwiseAbs().maxCoeff() + p.s.absolute_step;
    if (correction_size > allowed) {
      out.code = BRANCH, out.a = correction_size;
      return out;
    }
    // The data hold the corrected configuration's kinematics.
    const Mat6x Jn = p.derivative();
    const Mat6 jpn = p.passive_columns(Jn);
    Eigen::FullPivLU<Mat6> lun(jpn);
    const Mat6 jp = p.paper_passive(jpn);
    const double gap = (jp - reference).norm();
    double s = (s_min - gap) / (s_max + gap);
    const bool exact = s < std::max(p.s.track_singular_tolerance, 0.5 * sigma);
    if (exact) s = sigma_ratio(jp);
    const double det = lun.determinant();
    const double sign = det > 0 ? 1.0 : (det < 0 ? -1.0 : 0.0);
    if (sign != det_sign) {
      out.code = SINGULAR_DET, out.a = s;
      return out;
    }
    if (s < p.s.track_singular_tolerance) {
      out.code = SINGULAR_SIGMA, out.a = s;
      return out;
    }
    if (exact) set_reference(jp);
    q = qn, angles = an;
    J = Jn, Ja = p.columns(Jn, p.active), lu = lun;
    if (check_interference) {
      since += moved_sum;
      turned += moved_sum;
      if (turned > p.s.remeasure_turn) {
        double d = 0.0;
        for (int i = 0; i < n; ++i)
          for (int j = i + 1; j < n; ++j)
            d = std::max(d, (p.data.oMi[p.joint_ids[i]].translation() -
                             p.data.oMi[p.joint_ids[j]].translation()).norm());
        diameter = d, turned = 0.0;
      }
    }
    return out;
  }
};

}  // namespace

extern "C" {

#define LKM_API __attribute__((visibility("default")))

// The version of this C interface; kernel.py refuses a library of another one.
LKM_API int lkm_kernel_version() { return LKM_KERNEL_VERSION; }

// The Pinocchio release whose headers this library was compiled with.
LKM_API const char* lkm_pinocchio_version() { return PINOCCHIO_VERSION; }

// A closure problem: the model rebuilt joint by joint from the Python model
// (types 0-2 RX RY RZ, 3 revolute about axis, 4-6 RUBX RUBY RUBZ, 7 unbounded
// about axis), the weld constraint, the column maps and the settings.
PyMODINIT_FUNC PyInit__kernel(void);

LKM_API void* lkm_problem_new(int njoints, const int* types, const int* parents, const double* placements,
                      const double* axes, int joint1, const double* placement1, int joint2,
                      const double* placement2, const int* passive, const int* active, int n,
                      const int* joint_ids, const double* weights, const double* settings) try {
  std::unique_ptr<Problem> p(new Problem());
  for (int i = 0; i < njoints; ++i) {
    const SE3 M = se3_from(placements + 12 * i);
    const Eigen::Vector3d axis(axes[3 * i], axes[3 * i + 1], axes[3 * i + 2]);
    const std::string name = "j" + std::to_string(i + 1);
    switch (types[i]) {
      case 0: p->model.addJoint(parents[i], pinocchio::JointModelRX(), M, name); break;
      case 1: p->model.addJoint(parents[i], pinocchio::JointModelRY(), M, name); break;
      case 2: p->model.addJoint(parents[i], pinocchio::JointModelRZ(), M, name); break;
      case 3: p->model.addJoint(parents[i], pinocchio::JointModelRevoluteUnaligned(axis), M, name); break;
      case 4: p->model.addJoint(parents[i], pinocchio::JointModelRUBX(), M, name); break;
      case 5: p->model.addJoint(parents[i], pinocchio::JointModelRUBY(), M, name); break;
      case 6: p->model.addJoint(parents[i], pinocchio::JointModelRUBZ(), M, name); break;
      default:
        p->model.addJoint(parents[i], pinocchio::JointModelRevoluteUnboundedUnaligned(axis), M, name);
    }
  }
  p->data = pinocchio::Data(p->model);
  p->cm = pinocchio::FrameAnchorConstraintModel(p->model, joint1, se3_from(placement1), joint2,
                                                se3_from(placement2));
  p->cd = p->cm.createData();
  p->passive.assign(passive, passive + 6);
  p->active.assign(active, active + n - 6);
  p->joint_ids.assign(joint_ids, joint_ids + n);
  for (int k = 0; k < 6; ++k) p->weights[k] = weights[k];
  const double* s = settings;
  p->s = Settings{s[0], s[1], s[2], s[3], int(s[4]), int(s[5]), s[6], s[7], s[8], s[9],
                  s[10], int(s[11]), s[12], s[13], s[14], s[15]};
  p->jc = Mat6x::Zero(6, p->model.nv);
  p->de = Mat6x::Zero(6, p->model.nv);
  p->step = VecX::Zero(p->model.nv);
  return p.release();
} catch (const std::exception& error) {
  last_error = error.what();
  return nullptr;
}

LKM_API void lkm_problem_free(void* handle) { delete static_cast<Problem*>(handle); }

// The closure error (6) and its derivative (6 x nv, row-major) at q.
LKM_API int lkm_evaluate(void* handle, const double* q, double* error, double* derivative) try {
  Problem& p = *static_cast<Problem*>(handle);
  p.evaluate(Eigen::Map<const VecX>(q, p.model.nq));
  Eigen::Map<Vec6> error_out(error);
  error_out = p.error();
  Eigen::Map<Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::RowMajor>>(derivative, 6, p.model.nv) =
      p.derivative();
  return 0;
} catch (const std::exception& e) {
  last_error = e.what();
  return -1;
}

// Certified lower bound on sigma_min / sigma_max of m: 1 / (|m|_F |m^-1|_F), as
// |m|_2 <= |m|_F and 1 / sigma_min = |m^-1|_2 <= |m^-1|_F; 0 if m is not invertible.
double sigma_ratio_bound(const Mat6& m) {
  Eigen::FullPivLU<Mat6> lu(m);
  if (!lu.isInvertible()) return 0.0;
  return 1.0 / (m.norm() * lu.inverse().norm());
}

// Newton closure solve from the bound q and angles buffers (updated in place).
// info: iterations, raw error, normalised error, a certified lower bound on
// sigma_min / sigma_max of the normalised J_p at the returned iterate, which
// goes to the matrix buffer (6 x 6, row-major). Returns 0 converged, 1 budget
// ran out, 2 no step reduces the error.
LKM_API int lkm_solve(void* handle, int max_iterations) try {
  Problem& p = *static_cast<Problem*>(handle);
  VecX qv = Eigen::Map<const VecX>(p.q, p.model.nq);
  const int it = newton(p, qv, p.angles, p.passive_loop, max_iterations, false);
  Eigen::Map<VecX>(p.q, p.model.nq) = qv;
  p.jc.setZero();
  p.cm.jacobian(p.model, p.data, p.cd, p.jc);  // Jlog6 is the identity within tolerance
  const Mat6 m = p.paper_passive(p.passive_columns(p.jc));
  Eigen::Map<Eigen::Matrix<double, 6, 6, Eigen::RowMajor>>(p.matrix) = m;
  p.info[0] = it < 0 ? -1 - it : it;
  p.info[1] = p.raw;
  p.info[2] = p.merit;
  p.info[3] = sigma_ratio_bound(m);
  if (p.converged()) return 0;
  return it < 0 ? 2 : 1;
} catch (const std::exception& error) {
  last_error = error.what();
  return -1;
}

// The closure solve from home (closure.py: solve with q_guess None): Newton
// from the first-order prediction of the home tangent, and from home itself
// if that fails. Reads the actives buffer; results as lkm_solve's, the
// iterations those of both attempts.
LKM_API int lkm_solve_from_home(void* handle, int max_iterations) try {
  Problem& p = *static_cast<Problem*>(handle);
  const int n = int(p.joint_ids.size()), na = n - 6, nq = p.model.nq;
  const VecX home_q = Eigen::Map<const VecX>(p.home, nq);
  const VecX a = Eigen::Map<const VecX>(p.actives, na);
  const Mat6x& tangent = p.tangent_at_home(home_q);
  int status = 1, total = 0;
  for (int attempt = tangent.cols() ? 0 : 1; attempt < 2; ++attempt) {
    const Vec6 predicted = attempt == 0 ? Vec6(tangent * a) : Vec6(Vec6::Zero());
    Eigen::Map<VecX>(p.q, nq) = p.integrate(home_q, predicted, &a);
    for (int i = 0; i < n; ++i) p.angles[i] = 0.0;
    for (int k = 0; k < na; ++k) p.angles[p.active_loop[k]] = a[k];
    for (int k = 0; k < 6; ++k) p.angles[p.passive_loop[k]] = predicted[k];
    status = lkm_solve(handle, max_iterations - total);
    if (status < 0) return status;
    total += int(p.info[0]);
    if (status == 0 || total >= max_iterations) break;
  }
  p.info[0] = total;
  return status;
} catch (const std::exception& error) {
  last_error = error.what();
  return -1;
}

// Buffers for lkm_solve and lkm_solve_from_home: home (nq), actives (n - 6),
// q (nq), angles (n), matrix (36), info (4); passive (6) and active (n - 6)
// joints in loop order.
LKM_API int lkm_problem_bind(void* handle, const double* home, double* actives, double* q,
                              double* angles, double* matrix, double* info,
                              const int* passive_loop, const int* active_loop) try {
  Problem& p = *static_cast<Problem*>(handle);
  const int n = int(p.joint_ids.size());
  p.home = home, p.actives = actives, p.q = q, p.angles = angles, p.matrix = matrix, p.info = info;
  p.passive_loop.assign(passive_loop, passive_loop + 6);
  p.active_loop.assign(active_loop, active_loop + n - 6);
  return 0;
} catch (const std::exception& error) {
  last_error = error.what();
  return -1;
}

LKM_API void* lkm_tracker_new(void* handle, const double* q_pin, const double* angles, const double* low,
                      const double* high, const int* passive_loop, const int* active_loop,
                      int check_interference, ClearanceFn clearance_fn, double clearance,
                      double diameter, double margin) try {
  Problem& p = *static_cast<Problem*>(handle);
  Tracker* t = new Tracker(p, q_pin, angles, low, high, check_interference != 0, clearance_fn,
                           clearance, diameter, margin);
  t->passive_loop.assign(passive_loop, passive_loop + 6);
  t->active_loop.assign(active_loop, active_loop + t->n - 6);
  return t;
} catch (const std::exception& error) {
  last_error = error.what();
  return nullptr;
}

LKM_API void lkm_tracker_free(void* tracker) { delete static_cast<Tracker*>(tracker); }

// sigma_min / sigma_max of the singularity monitor's reference (at the start: exact).
LKM_API double lkm_tracker_sigma(void* tracker) { return static_cast<Tracker*>(tracker)->sigma; }

LKM_API double lkm_tracker_exact_sigma(void* tracker) try {
  return static_cast<Tracker*>(tracker)->exact_sigma();
} catch (const std::exception& error) {
  last_error = error.what();
  return std::nan("");
}

LKM_API void lkm_tracker_angles(void* tracker, double* angles) {
  const Tracker& t = *static_cast<Tracker*>(tracker);
  Eigen::Map<VecX>(angles, t.n) = t.angles;
}

// Track rows first..last-1 of path (rows x (n - 6) active angles); each reached row's angles go to
// out (rows x n). Returns the first row not reached (last if all were), with
// the reason code and its numbers in report.
LKM_API int lkm_tracker_run(void* tracker, const double* path, int first, int last, double* out,
                    double* report) {
  Tracker& t = *static_cast<Tracker*>(tracker);
  const int na = t.n - 6;
  int row = first;
  try {
    for (; row < last; ++row) {
      const Outcome o = t.advance(Eigen::Map<const VecX>(path + na * row, na));
      if (o) {
        report[0] = o.code, report[1] = o.a, report[2] = o.b;
        return row;
      }
      Eigen::Map<VecX>(out + t.n * row, t.n) = t.angles;
    }
  } catch (const CallbackFailed&) {
    report[0] = CALLBACK_FAILED;
    return row;
  } catch (const std::exception& error) {
    last_error = error.what();
    report[0] = FAILED;
    return row;
  }
  report[0] = OK;
  return last;
}

// The message of the last C++ exception caught on this thread.
LKM_API const char* lkm_last_error() { return last_error.c_str(); }

}  // extern "C"

// An importable module, so that the library is found like any extension.
static struct PyModuleDef kernel_module = {PyModuleDef_HEAD_INIT, "_kernel",
                                           "Compiled closure kernels (loaded with ctypes).", -1,
                                           nullptr};

PyMODINIT_FUNC PyInit__kernel(void) { return PyModule_Create(&kernel_module); }
