// The closure engine (see lkm/engine.hpp): kinematics, velocity analysis,
// the damped Newton solve and the clearance.

#include "lkm/engine.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/LU>
#include <Eigen/SVD>

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/geometry.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/spatial.hpp>

#include "lkm/capsules.hpp"
#include "lkm/lean_data.hpp"
#include "lkm/modes.hpp"

namespace lkm {

using pinocchio::SE3;

Engine::Engine(const pinocchio::Model& model, const pinocchio::FrameAnchorConstraintModel& weld,
               const pinocchio::GeometryModel& geometry, const std::vector<int>& joint_ids,
               const std::vector<int>& capsule_links, int end_effector_frame, double length_scale,
               const Eigen::MatrixXd& limits, const std::vector<int>& active,
               const Settings& settings)
    : model_(model),
      weld_(weld),
      geometry_(without_pairs(geometry)),
      data_(lean_data(model_)),
      measure_data_(lean_data(model_)),
      weld_data_(weld_.createData()),
      geometry_data_(geometry_),
      ee_frame_(end_effector_frame),
      scale_(length_scale),
      s_(settings) {
  const int n = int(joint_ids.size());
  if (n < 7) throw std::invalid_argument("a closed chain needs at least 7 joints");
  if (limits.rows() != n || limits.cols() != 2)
    throw std::invalid_argument("limits must be an (n, 2) array");
  if (!(length_scale > 0.0)) throw std::invalid_argument("length_scale must be positive");
  if (end_effector_frame < 0 || end_effector_frame >= int(model_.nframes))
    throw std::invalid_argument("no such end-effector frame");
  for (int i = 0; i < n; ++i) {
    const int j = joint_ids[std::size_t(i)];
    if (j <= 0 || j >= int(model_.njoints)) throw std::invalid_argument("no such joint id");
    const int nq = model_.joints[j].nq(), nv = model_.joints[j].nv();
    if (nv != 1 || (nq != 1 && nq != 2))
      throw std::invalid_argument("every loop joint must be revolute (nv = 1)");
    joint_ids_.push_back(j);
    idx_q_.push_back(model_.joints[j].idx_q());
    idx_v_.push_back(model_.joints[j].idx_v());
    continuous_.push_back(nq == 2);
  }
  if (int(model_.nv) != n) throw std::invalid_argument("the model has joints outside the loop");
  const std::vector<int>& links = capsule_links;
  if (int(links.size()) != n)
    throw std::invalid_argument("capsule_links must name the link of each of the n capsules");
  capsules_.reset(new Capsules(geometry_, links, scale_, s_.tie_tolerance));
  low_ = limits.col(0);
  high_ = limits.col(1);
  weights_ << 1.0 / scale_, 1.0 / scale_, 1.0 / scale_, 1.0, 1.0, 1.0;
  raw_tolerance_ = std::max(s_.tolerance, s_.rounding_floor * scale_);
  q_pin_ = pinocchio::neutral(model_);
  measure_q_ = q_pin_;
  jc_ = Mat6x::Zero(6, n);
  de_ = Mat6x::Zero(6, n);
  loop_ = Mat6x::Zero(6, n);
  std::vector<bool> is_active(n, false);
  for (const int i : active) {
    if (i < 0 || i >= n || is_active[i]) throw std::invalid_argument("bad active set");
    is_active[i] = true;
  }
  for (int i = 0; i < n; ++i) (is_active[i] ? active_ : passive_).push_back(i);
  if (passive_.size() != 6) throw std::invalid_argument("an active set of n - 6 joints is needed");
  // The home tangent d q_p / d q_a (Eq. 10), the solve's first-order start.
  evaluate(VecX::Zero(n));
  derivative();
  Eigen::FullPivLU<Mat6> lu(columns6(de_, passive_));
  if (lu.isInvertible()) tangent_ = -lu.solve(columns(de_, active_));
  const double det = lu.determinant();
  home_det_sign_ = det > 0 ? 1.0 : (det < 0 ? -1.0 : 0.0);
  home_sigma_ = sigma_ratio(paper_passive(columns6(jc_, passive_)));
  eliminator_.reset(new modes::Eliminator(loop_jacobian_here(), scale_, passive_));
}

void Engine::evaluate(const VecX& angles) {
  to_pinocchio(angles, q_pin_);
  pinocchio::forwardKinematics(model_, data_, q_pin_);
  jacobians_fresh_ = false;
  weld_data_.oMc1 = weld_.joint1_id > 0 ? SE3(data_.oMi[weld_.joint1_id] * weld_.joint1_placement)
                                        : weld_.joint1_placement;
  weld_data_.oMc2 = weld_.joint2_id > 0 ? SE3(data_.oMi[weld_.joint2_id] * weld_.joint2_placement)
                                        : weld_.joint2_placement;
  weld_data_.c1Mc2 = weld_data_.oMc1.actInv(weld_data_.oMc2);
  weld_data_.constraint_position_error = pinocchio::log6(weld_data_.c1Mc2).toVector();
  const Vec6& e = weld_data_.constraint_position_error;
  raw_ = e.norm();
  merit_ = weights_.cwiseProduct(e).norm();
}

const Mat6x& Engine::derivative() {
  constraint_jacobian();
  Mat6 jlog;
  pinocchio::Jlog6(weld_data_.c1Mc2.inverse(), jlog);
  de_.noalias() = jlog.lazyProduct(jc_);
  return de_;
}

Mat6 Engine::passive_derivative() {
  constraint_jacobian();
  Mat6 jlog;
  pinocchio::Jlog6(weld_data_.c1Mc2.inverse(), jlog);
  return jlog.lazyProduct(columns6(jc_, passive_));
}

void Engine::jacobians() {
  if (!jacobians_fresh_) pinocchio::computeJointJacobians(model_, data_);
  jacobians_fresh_ = true;
}

const Mat6x& Engine::constraint_jacobian() {
  jacobians();
  pin_jc_.setZero(6, model_.nv);
  weld_.jacobian(model_, data_, weld_data_, pin_jc_);
  for (int i = 0; i < n(); ++i) jc_.col(i) = pin_jc_.col(idx_v_[i]);
  return jc_;
}

const Mat6x& Engine::loop_jacobian_here() {
  constraint_jacobian();
  const Mat6 X = weld_data_.oMc1.toActionMatrix();
  loop_.topRows<3>().noalias() = -X.bottomRows<3>().lazyProduct(jc_);
  loop_.bottomRows<3>().noalias() = -X.topRows<3>().lazyProduct(jc_);
  return loop_;
}

Vec6 Engine::closure_error(const VecX& angles) {
  Lock lock(*this);
  evaluate(check(angles));
  return error();
}

double Engine::closure_norm(const VecX& angles) {
  Lock lock(*this);
  evaluate(check(angles));
  return normalised_error_here();
}

LoopJacobian Engine::loop_jacobian(const VecX& angles) {
  LoopJacobian r;
  Lock lock(*this);
  evaluate(check(angles));
  r.closure_norm = normalised_error_here();
  r.jacobian = loop_jacobian_here();
  return r;
}

Eigen::MatrixXd Engine::closure_error_jacobian(const VecX& angles) {
  Lock lock(*this);
  evaluate(check(angles));
  return derivative();
}

VelocityStatus Engine::status_of(double norm, double sigma, const VecX& values) const {
  if (!(norm <= s_.closure_tolerance)) return VelocityStatus::not_closed;
  if (!(sigma > s_.singular_tolerance)) return VelocityStatus::singular;
  if (!values.allFinite()) return VelocityStatus::not_finite;
  return VelocityStatus::ok;
}

VelocityResult Engine::joint_rates(const VecX& angles, const VecX& active_rates) {
  Lock lock(*this);
  evaluate(check(angles));
  return velocity_here(check_active(active_rates), false);
}

VelocityResult Engine::end_effector_twist(const VecX& angles, const VecX& active_rates) {
  Lock lock(*this);
  evaluate(check(angles));
  return velocity_here(check_active(active_rates), true);
}

BatchResult Engine::joint_rates_batch(const RowMatX& Q, const RowMatX& R) {
  return velocity_batch(Q, R, false);
}

BatchResult Engine::end_effector_twist_batch(const RowMatX& Q, const RowMatX& R) {
  return velocity_batch(Q, R, true);
}

VelocityResult Engine::velocity_here(const VecX& active_rates, bool twist) {
  VelocityResult r;
  VecX rates(n());
  r.closure_norm = normalised_error_here();
  r.sigma = rates_here(active_rates, rates);
  r.status = status_of(r.closure_norm, r.sigma, rates);
  if (twist) {
    r.values = twist_here(rates);
    if (r.status == VelocityStatus::ok && !r.values.allFinite()) r.status = VelocityStatus::not_finite;
  } else {
    r.values.swap(rates);
  }
  return r;
}

BatchResult Engine::velocity_batch(const RowMatX& Q, const RowMatX& R, bool twist) {
  check_batch(Q, R);
  const Eigen::Index k = Q.rows();
  BatchResult b;
  b.values.resize(k, twist ? 6 : n());
  b.sigma.resize(k), b.closure_norm.resize(k), b.status.resize(k);
  Lock lock(*this);
  for (Eigen::Index t = 0; t < k; ++t) {
    evaluate(Q.row(t).transpose());
    const VelocityResult r = velocity_here(R.row(t).transpose(), twist);
    b.closure_norm[t] = r.closure_norm;
    b.sigma[t] = r.sigma;
    b.status[t] = int(r.status);
    b.values.row(t) = r.values.transpose();
  }
  return b;
}

SolveResult Engine::solve(const VecX& actives, const VecX* guess, int max_iterations) {
  const VecX a = check_active(actives);
  const bool from_home = guess == nullptr;
  VecX start;
  if (!from_home) start = check(*guess);
  Lock lock(*this);
  return from_home ? solve_from_home(a, max_iterations) : solve_from(a, start, max_iterations);
}

std::optional<VecX> Engine::close(const VecX& actives) {
  const VecX a = check_active(actives);
  SolveResult r;
  {
    Lock lock(*this);
    r = solve_from_home(a, s_.max_iterations);
  }
  if (!r.converged() || !regular(r)) return std::nullopt;
  for (int i = 0; i < n(); ++i)
    if (r.angles[i] < low_[i] || r.angles[i] > high_[i]) return std::nullopt;
  return r.angles;
}

BatchSolution Engine::solve_batch(const RowMatX& A, int max_iterations) {
  if (A.cols() != int(active_.size()) || !A.allFinite())
    throw std::invalid_argument("(k, n - 6) finite actives needed");
  const Eigen::Index k = A.rows();
  BatchSolution b;
  b.configurations.resize(k, n());
  b.status.resize(k);
  b.iterations.resize(k);
  Lock lock(*this);
  for (Eigen::Index t = 0; t < k; ++t) {
    const SolveResult r = solve_from_home(A.row(t).transpose(), max_iterations);
    const bool ok = r.converged() && regular(r);
    b.status[t] = int(ok || !r.converged() ? r.status : SolveStatus::singular);
    b.iterations[t] = r.iterations;
    if (ok)
      b.configurations.row(t) = r.angles.transpose();
    else
      b.configurations.row(t).setConstant(std::numeric_limits<double>::quiet_NaN());
  }
  return b;
}

Clearance Engine::clearance(const VecX& angles) {
  Lock lock(*this);
  return measure(check(angles));
}

VecX Engine::distances(const VecX& angles) {
  Lock lock(*this);
  place_capsules(check(angles));
  return capsules_->all();
}

Placements Engine::placements(const VecX& angles) {
  Placements r;
  r.joint_positions.resize(n(), 3);
  Lock lock(*this);
  evaluate(check(angles));
  for (int i = 0; i < n(); ++i)
    r.joint_positions.row(i) = data_.oMi[joint_ids_[i]].translation().transpose();
  r.end_effector = pinocchio::updateFramePlacement(model_, data_, ee_frame_).toHomogeneousMatrix();
  return r;
}

std::vector<std::pair<std::string, double>> Engine::primitive_times(const VecX& angles,
                                                                   int count) {
  if (count < 1) throw std::invalid_argument("count must be at least 1");
  std::vector<std::pair<std::string, double>> times;
  {
    Lock lock(*this);
    check(angles);
    auto clock = [] { return std::chrono::steady_clock::now(); };
    auto per = [count](auto t0, auto t1) {
      return std::chrono::duration<double>(t1 - t0).count() / count;
    };
    auto t0 = clock();
    for (int i = 0; i < count; ++i) to_pinocchio(angles, q_pin_);
    auto t1 = clock();
    times.emplace_back("configuration", per(t0, t1));
    t0 = clock();
    for (int i = 0; i < count; ++i) pinocchio::forwardKinematics(model_, data_, q_pin_);
    t1 = clock();
    times.emplace_back("forwardKinematics", per(t0, t1));
    t0 = clock();
    for (int i = 0; i < count; ++i) weld_.calc(model_, data_, weld_data_);
    t1 = clock();
    times.emplace_back("FrameAnchorConstraintModel::calc", per(t0, t1));
    t0 = clock();
    for (int i = 0; i < count; ++i) pinocchio::computeJointJacobians(model_, data_);
    t1 = clock();
    times.emplace_back("computeJointJacobians (after the kinematics)", per(t0, t1));
    t0 = clock();
    for (int i = 0; i < count; ++i) weld_.jacobian(model_, data_, weld_data_, pin_jc_);
    t1 = clock();
    times.emplace_back("FrameAnchorConstraintModel::jacobian", per(t0, t1));
    Mat6 jlog;
    t0 = clock();
    for (int i = 0; i < count; ++i) pinocchio::Jlog6(weld_data_.c1Mc2.inverse(), jlog);
    t1 = clock();
    times.emplace_back("Jlog6", per(t0, t1));
    const Mat6 jp = passive_derivative();
    Vec6 x = Vec6::Zero();
    t0 = clock();
    for (int i = 0; i < count; ++i) x += Eigen::PartialPivLU<Mat6>(jp).solve(error());
    t1 = clock();
    times.emplace_back("LU solve", per(t0, t1));
    VecX a = angles;
    t0 = clock();
    for (int i = 0; i < count; ++i) evaluate(a);
    t1 = clock();
    times.emplace_back("evaluate (configuration, kinematics, log6)", per(t0, t1));
    t0 = clock();
    for (int i = 0; i < count; ++i) x += passive_derivative().col(0);
    t1 = clock();
    times.emplace_back("passive derivative", per(t0, t1));
  }
  return times;
}

const VecX& Engine::check(const VecX& angles) const {
  if (angles.size() != n() || !angles.allFinite())
    throw std::invalid_argument("a configuration of n finite angles is needed");
  return angles;
}

const VecX& Engine::check_active(const VecX& values) const {
  if (values.size() != int(active_.size()) || !values.allFinite())
    throw std::invalid_argument("one finite value per active joint is needed");
  return values;
}

void Engine::check_batch(const RowMatX& Q, const RowMatX& R) const {
  if (Q.cols() != n() || R.cols() != int(active_.size()) || Q.rows() != R.rows() ||
      !Q.allFinite() || !R.allFinite())
    throw std::invalid_argument("(k, n) configurations and (k, n - 6) finite rates are needed");
}

void Engine::to_pinocchio(const VecX& angles, VecX& q) const {
  for (int i = 0; i < n(); ++i) {
    if (continuous_[i]) {
      ::sincos(angles[i], &q[idx_q_[i] + 1], &q[idx_q_[i]]);
    } else {
      q[idx_q_[i]] = angles[i];
    }
  }
}

Mat6x Engine::columns(const Mat6x& m, const std::vector<int>& cols) const {
  Mat6x out(6, cols.size());
  for (std::size_t k = 0; k < cols.size(); ++k) out.col(k) = m.col(cols[k]);
  return out;
}

Mat6 Engine::columns6(const Mat6x& m, const std::vector<int>& cols) const {
  Mat6 out;
  for (int k = 0; k < 6; ++k) out.col(k) = m.col(cols[k]);
  return out;
}

double Engine::rates_here(const VecX& active_rates, VecX& rates) {
  loop_jacobian_here();
  Mat6 jp;
  Eigen::Matrix<double, 6, Eigen::Dynamic> ja(6, active_.size());
  for (int k = 0; k < 6; ++k) jp.col(k) = loop_.col(passive_[k]);
  for (std::size_t k = 0; k < active_.size(); ++k) ja.col(k) = loop_.col(active_[k]);
  jp.bottomRows<3>() /= scale_;
  ja.bottomRows<3>() /= scale_;
  for (std::size_t k = 0; k < active_.size(); ++k) rates[active_[k]] = active_rates[k];
  // A certified lower bound settles regular J_p; the SVD is taken only otherwise.
  Eigen::FullPivLU<Mat6> lu(jp);
  double sigma = 0.0;
  if (lu.isInvertible()) {
    const Mat6 inverse = lu.inverse();
    sigma = 1.0 / (jp.norm() * inverse.norm());
    if (sigma > s_.singular_tolerance) {
      const Vec6 passive = inverse * (-(ja.lazyProduct(active_rates)));
      for (int k = 0; k < 6; ++k) rates[passive_[k]] = passive[k];
      return sigma;
    }
  }
  sigma = sigma_ratio(jp);
  if (sigma > s_.singular_tolerance) {
    Eigen::JacobiSVD<Mat6> svd(jp, Eigen::ComputeFullU | Eigen::ComputeFullV);
    const Vec6 passive = svd.solve(-(ja.lazyProduct(active_rates)));
    for (int k = 0; k < 6; ++k) rates[passive_[k]] = passive[k];
    return sigma;
  }
  for (int k = 0; k < 6; ++k) rates[passive_[k]] = std::numeric_limits<double>::quiet_NaN();
  return sigma;
}

Vec6 Engine::twist_here(const VecX& rates) {
  jacobians();
  pin_jee_.setZero(6, model_.nv);
  pinocchio::getFrameJacobian(model_, data_, ee_frame_, pinocchio::WORLD, pin_jee_);
  Vec6 motion = Vec6::Zero();
  for (int i = 0; i < n(); ++i) motion += pin_jee_.col(idx_v_[i]) * rates[i];
  Vec6 twist;
  twist << motion.tail<3>(), motion.head<3>();
  return twist;
}

int Engine::newton(VecX& angles, int max_iterations, bool evaluated, bool& stagnated) {
  stagnated = false;
  if (!evaluated) evaluate(angles);
  int iterations = 0;
  VecX trial(n());
  while (!converged() && iterations < max_iterations) {
    const Mat6 jp = passive_derivative();
    const Vec6 step = Eigen::PartialPivLU<Mat6>(jp).solve(-error());
    const double raw = raw_, merit = merit_;
    double alpha = 1.0;
    while (true) {
      trial = angles;
      for (int k = 0; k < 6; ++k) trial[passive_[k]] += alpha * step[k];
      evaluate(trial);
      if (merit_ <= (1.0 - s_.armijo * alpha) * merit) break;  // false for NaN
      alpha *= 0.5;
      if (alpha < s_.min_step) {
        evaluate(angles);
        raw_ = raw, merit_ = merit;
        stagnated = true;
        return iterations;
      }
    }
    angles.swap(trial);
    ++iterations;
  }
  return iterations;
}

void Engine::finish(SolveResult& r, VecX& angles, int iterations, bool stagnated) {
  r.iterations = iterations;
  r.error_norm = raw_;
  r.normalised_error = merit_;
  r.status = converged() ? SolveStatus::converged
                         : (stagnated ? SolveStatus::stagnated : SolveStatus::budget);
  // Within the tolerance of closure Jlog6 is the identity: J_c alone gives sigma.
  r.passive_matrix = paper_passive(columns6(constraint_jacobian(), passive_));
  // A certified lower bound on sigma_min / sigma_max: 1 / (|m|_F |m^-1|_F),
  // since |m|_2 <= |m|_F and 1 / sigma_min = |m^-1|_2 <= |m^-1|_F; 0 if m is
  // singular. The inverse and the sign of the determinant are kept for the
  // branch test (branch.hpp).
  Eigen::FullPivLU<Mat6> lu(r.passive_matrix);
  if (lu.isInvertible()) {
    inverse_ = lu.inverse();
    r.sigma_bound = 1.0 / (r.passive_matrix.norm() * inverse_.norm());
    const double det = lu.determinant();
    det_sign_ = det > 0 ? 1.0 : (det < 0 ? -1.0 : 0.0);
  } else {
    r.sigma_bound = 0.0;
    det_sign_ = 0.0;
  }
  r.angles.swap(angles);
}

Vec6 Engine::tangent_at_solution(const VecX& d) const {
  Vec6 v = Vec6::Zero();
  for (std::size_t k = 0; k < active_.size(); ++k) v.noalias() += jc_.col(active_[k]) * d[k];
  const Vec6 moved = weld_data_.oMc1.toActionMatrix() * v;
  return -(inverse_ * weights_.cwiseProduct(moved));
}

SolveResult Engine::solve_from(const VecX& a, VecX angles, int max_iterations) {
  for (std::size_t k = 0; k < active_.size(); ++k) angles[active_[k]] = a[k];
  bool stagnated = false;
  const int it = newton(angles, max_iterations, false, stagnated);
  SolveResult r;
  finish(r, angles, it, stagnated);
  return r;
}

Vec6 Engine::prediction(const VecX& a) {
  if (!curvature_known_) {
    curvature_known_ = true;
    const double h = 1e-4;
    std::vector<Mat6x> slopes;
    for (std::size_t k = 0; k < active_.size(); ++k) {
      Mat6x sides[2];
      for (int side = 0; side < 2; ++side) {
        VecX angles = VecX::Zero(n());
        angles[active_[k]] = side ? -h : h;
        const Vec6 first = tangent_.col(k) * angles[active_[k]];
        for (int j = 0; j < 6; ++j) angles[passive_[j]] = first[j];
        bool stagnated = false;
        newton(angles, s_.max_iterations, false, stagnated);
        if (!converged()) return tangent_ * a;  // no curvature: first order only
        derivative();
        Eigen::FullPivLU<Mat6> lu(columns6(de_, passive_));
        if (!lu.isInvertible()) return tangent_ * a;
        sides[side] = -lu.solve(columns(de_, active_));
      }
      slopes.push_back((sides[0] - sides[1]) / (2.0 * h));
    }
    curvature_ = slopes;
  }
  Vec6 predicted = tangent_ * a;
  for (std::size_t k = 0; k < curvature_.size(); ++k)
    predicted.noalias() += 0.5 * a[k] * (curvature_[k] * a);
  return predicted;
}

SolveResult Engine::solve_from_home(const VecX& a, int max_iterations) {
  VecX angles(n());
  int total = 0;
  bool stagnated = false;
  for (int attempt = tangent_.cols() ? 0 : 1; attempt < 2; ++attempt) {
    angles.setZero();
    for (std::size_t k = 0; k < active_.size(); ++k) angles[active_[k]] = a[k];
    if (attempt == 0) {
      // The prediction uses the actives' pose (angles wrapped): a huge active
      // angle must not make a huge passive start.
      VecX wrapped(a.size());
      for (Eigen::Index k = 0; k < a.size(); ++k) wrapped[k] = wrap(a[k]);
      const Vec6 predicted = prediction(wrapped);
      for (int k = 0; k < 6; ++k) angles[passive_[k]] = predicted[k];
      last_prediction_ = predicted;
    }
    total += newton(angles, max_iterations - total, false, stagnated);
    if (converged() || total >= max_iterations) break;
  }
  SolveResult r;
  finish(r, angles, total, stagnated);
  return r;
}

void Engine::place_capsules(const VecX& angles) {
  to_pinocchio(angles, measure_q_);
  pinocchio::forwardKinematics(model_, measure_data_, measure_q_);
  pinocchio::updateGeometryPlacements(model_, measure_data_, geometry_, geometry_data_);
  capsules_->place(geometry_data_);
}

pinocchio::GeometryModel Engine::without_pairs(const pinocchio::GeometryModel& geometry) {
  pinocchio::GeometryModel copy(geometry);
  copy.removeAllCollisionPairs();
  return copy;
}

Clearance Engine::measure(const VecX& angles) {
  place_capsules(angles);
  return capsules_->closest();
}

double Engine::diameter_here() const {
  double d = 0.0;
  for (int i = 0; i < n(); ++i)
    for (int j = i + 1; j < n(); ++j)
      d = std::max(d, (data_.oMi[joint_ids_[i]].translation() -
                       data_.oMi[joint_ids_[j]].translation()).norm());
  return d;
}

Engine::~Engine() = default;

}  // namespace lkm
