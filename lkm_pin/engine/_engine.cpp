// The closure engine of lkm-pin: the loop-closure solve, the path tracker, the
// velocity analysis and the link clearance of a closed revolute chain, on
// Pinocchio's own C++ kinematics, constraint and collision code. It is bound
// to Python with boost.python and eigenpy, as Pinocchio's own bindings are,
// so that it takes the very pin.Model, pin.FrameAnchorConstraintModel and
// pin.GeometryModel objects the package parsed from the URDF.
//
// Conventions: every joint-indexed vector is in loop order (joints A, B, C,
// ...), angles in radians; the engine converts to Pinocchio's configuration
// (cos/sin pairs for continuous joints) itself. The state of every iteration
// is the vector of loop angles, so what is returned is exactly the point that
// was evaluated. Twists and loop-Jacobian columns are in the paper's (w; v)
// order, in the fixed frame; Pinocchio's error and constraint Jacobian are in
// its (v; w) order.
//
// Thread safety: an Engine owns its Pinocchio data (one for the solve, one
// for the clearance) and its capsules' placements; a mutex serialises its
// calls, which run without the GIL.

#include <pinocchio/fwd.hpp>

#include <boost/python.hpp>
#include <eigenpy/eigenpy.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/LU>
#include <Eigen/SVD>

#include <pinocchio/algorithm/constrained-dynamics.hpp>
#include <pinocchio/algorithm/energy.hpp>
#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/geometry.hpp>
#include <pinocchio/algorithm/jacobian.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/collision/coal-pinocchio-conversions.hpp>
#include <pinocchio/constraints.hpp>
#include <pinocchio/multibody/data.hpp>
#include <pinocchio/multibody/geometry.hpp>
#include <pinocchio/multibody/model.hpp>
#include <pinocchio/spatial/explog.hpp>

#include "modes.hpp"

#include <coal/BV/AABB.h>
#include <coal/collision_data.h>
#include <coal/distance_func_matrix.h>
#include <coal/narrowphase/narrowphase.h>
#include <coal/shape/geometric_shapes.h>
#include <coal/shape/geometric_shapes_utility.h>

namespace bp = boost::python;

namespace lkm {

using pinocchio::SE3;
typedef Eigen::Matrix<double, 6, 1> Vec6;
typedef Eigen::Matrix<double, 6, 6> Mat6;
typedef Eigen::Matrix<double, 6, Eigen::Dynamic> Mat6x;
typedef Eigen::VectorXd VecX;
typedef Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> RowMatX;

// ------------------------------------------------------------------ settings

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

// ------------------------------------------------------------------ results

struct Clearance {
  double distance = std::numeric_limits<double>::infinity();
  int pair = -1;  // index of the pair in pair order (links (i, j), i < j, ascending)
  int link1 = -1, link2 = -1;
};

// Whether a velocity result holds.
enum class VelocityStatus { ok = 0, not_closed = 1, singular = 2, not_finite = 3 };

struct VelocityResult {
  VecX values;                  // joint rates (loop order) or the twist (w; v_O)
  VelocityStatus status = VelocityStatus::ok;
  double sigma = 0.0;           // sigma_min / sigma_max of the normalised J_p (or a lower bound)
  double closure_norm = 0.0;    // the normalised closure error
  bool ok() const { return status == VelocityStatus::ok; }
};

struct BatchResult {
  RowMatX values;               // one row per configuration
  Eigen::VectorXi status;       // VelocityStatus values
  VecX sigma, closure_norm;
};

struct LoopJacobian {
  Eigen::MatrixXd jacobian;     // 6 x n, rows (w; v_O), loop columns
  double closure_norm = 0.0;    // the normalised closure error
};

struct Placements {
  RowMatX joint_positions;      // (n, 3), loop order
  Eigen::Matrix4d end_effector = Eigen::Matrix4d::Identity();  // oMe, homogeneous
};

struct BatchSolution {
  RowMatX configurations;      // NaN rows where no solution
  Eigen::VectorXi status;      // SolveStatus values
  Eigen::VectorXi iterations;
};

struct SolveResult {
  VecX angles;
  int iterations = 0;
  double error_norm = 0.0;       // |e|
  double normalised_error = 0.0;  // |D e|
  SolveStatus status = SolveStatus::stagnated;
  double sigma_bound = 0.0;  // certified lower bound on sigma_min / sigma_max of J_p
  Mat6 passive_matrix = Mat6::Zero();  // a matrix with the singular values of the normalised J_p
  bool converged() const { return status == SolveStatus::converged; }
};

struct TrackResult {
  RowMatX configurations;  // the rows reached, loop order
  int rows = 0;            // how many
  StopReason reason = StopReason::none;
  StopCause cause = StopCause::none;
  StopCause inner = StopCause::none;  // for a failure called a singularity: what failed
  double value = 0.0;                 // sigma, error, turn or correction of the cause
  double inner_value = 0.0;
  int joint = -1;                     // for a limit: the joint (loop index)
  double joint_value = 0.0;           // ... and the angle it would reach
  Clearance clearance;                // for an interference: the last clearance measured
  VecX last_configuration;            // the furthest closed configuration reached
  double sigma = 0.0;                 // sigma_min / sigma_max of the normalised J_p there
  bool stopped() const { return reason != StopReason::none; }
};

// Every assembly mode at given actives (see modes.hpp), polished by Newton.
struct ModeResult {
  RowMatX configurations;       // one row per real mode, passive angles wrapped to [-pi, pi)
  VecX error_norm, sigma;       // |e| and sigma_min / sigma_max of the normalised J_p, per mode
  VecX clearance;               // smallest capsule distance per mode (inf without capsules)
  Eigen::VectorXi link1, link2;  // the two links of that distance
  Eigen::VectorXi iterations;   // Newton iterations of each polish
  int complex_count = 0;        // complex solutions of the passive chain (real ones included)
  int real_eigenvalues = 0;     // real eigenvalues (candidates), before polishing
  int merged = 0;               // candidates that polished onto another one's mode (double roots)
  bool complete = false;        // every check passed: the modes are all there are
  std::string problem;          // what failed otherwise
  int first = 0;                // the passive joint (0..5) that had role 1
  bool reversed = false;        // whether the roles ran backwards around the loop
  int attempts = 0;             // eliminations tried
};

// ------------------------------------------------------------------ engine

struct ReleaseGIL {
  PyThreadState* state;
  ReleaseGIL() : state(PyEval_SaveThread()) {}
  ~ReleaseGIL() { PyEval_RestoreThread(state); }
};

double sigma_ratio(const Mat6& m) {
  Eigen::JacobiSVD<Mat6> svd(m);
  const Vec6 s = svd.singularValues();
  return s[0] > 0.0 ? s[5] / s[0] : 0.0;
}

// A candidate mode may move this far [rad] when polished; modes closer than
// kModeDistinction [rad] in every angle are one.
constexpr double kModePolishDistance = 1e-3;
constexpr double kModeDistinction = 1e-6;

// The angle in (-pi, pi] of the same pose, with sin and cos's exact argument
// reduction (fmod by the double 2 pi drifts from it beyond about 1e12 rad).
double wrap(double angle) {
  double s, c;
  ::sincos(angle, &s, &c);
  return std::atan2(s, c);
}

// The same in [-pi, pi).
double wrap_below(double angle) {
  const double w = wrap(angle);
  return w == M_PI ? -M_PI : w;
}

// ------------------------------------------------------------------ lean data

// Pinocchio's Data of a model without the second-order derivatives of the
// inverse dynamics. DataTpl(model) allocates and zeroes four nv x nv x nv
// tensors (d2tau_dqdq, d2tau_dvdv, d2tau_dqdv, d2tau_dadq: 2 GB at nv = 400,
// far more than all the rest), which only computeRNEASecondOrderDerivatives
// uses; the engine never calls it. This sets every other member as
// DataTpl(model) of Pinocchio 4.1 does (the release the engine is built
// against, which the import checks) and leaves those four empty;
// model.check(data) is checked on the result.
pinocchio::Data lean_data(const pinocchio::Model& model) {
  typedef pinocchio::Data Data;
  typedef Data::Motion Motion;
  typedef Data::Force Force;
  typedef Data::Inertia Inertia;
  typedef Data::Matrix6 Matrix6;
  typedef Data::Matrix6x Matrix6x;
  typedef Data::Matrix3x Matrix3x;
  typedef Data::MatrixXs MatrixXs;
  typedef Data::RowMatrixXs RowMatrixXs;
  typedef Data::VectorXs VectorXs;
  typedef Data::RowVectorXs RowVectorXs;
  typedef Data::Vector3 Vector3;
  typedef pinocchio::JointIndex JointIndex;
  const std::size_t nj = std::size_t(model.njoints);
  const int nv = model.nv, nvx = model.nvExtended;
  Data d;
  d.q_in = pinocchio::neutral(model);
  d.v_in = d.a_in = d.tau_in = VectorXs::Zero(nv);
  for (auto* m : {&d.a, &d.oa, &d.oa_drift, &d.oa_augmented, &d.a_gf, &d.oa_gf, &d.v, &d.ov})
    m->assign(nj, Motion::Zero());
  for (auto* f : {&d.f, &d.of, &d.of_augmented, &d.h, &d.oh}) f->assign(nj, Force::Zero());
  d.oMi.assign(nj, Data::SE3::Identity());
  d.liMi.assign(nj, Data::SE3::Identity());
  d.tau = d.nle = d.g = VectorXs::Zero(nv);
  d.oMf.assign(std::size_t(model.nframes), Data::SE3::Identity());
  d.Ycrb.assign(nj, Inertia::Zero());
  d.dYcrb.assign(nj, Inertia::Matrix6::Zero());
  d.M = MatrixXs::Zero(nv, nv);
  d.Minv = RowMatrixXs::Zero(nv, nv);
  d.C = MatrixXs::Zero(nv, nv);
  for (auto* m : {&d.dHdq, &d.dFdq, &d.dFdv, &d.dFda, &d.SDinv, &d.UDinv}) *m = Matrix6x::Zero(6, nv);
  d.IS = MatrixXs::Zero(6, nv);
  for (auto* m : {&d.vxI, &d.Ivx, &d.B}) m->assign(nj, Inertia::Matrix6::Zero());
  d.oinertias.assign(nj, Inertia::Zero());
  d.oYcrb.assign(nj, Inertia::Zero());
  d.doYcrb.assign(nj, Inertia::Matrix6::Zero());
  d.ddq = VectorXs::Zero(nv);
  for (auto* m : {&d.Yaba, &d.oYaba, &d.oYaba_augmented, &d.oL, &d.oK})
    m->assign(nj, Inertia::Matrix6::Zero());
  d.u = VectorXs::Zero(nv);
  d.Ag = d.dAg = Matrix6x::Zero(6, nv);
  d.hg = d.dhg = Force::Zero();
  d.Ig = Inertia::Zero();
  d.Fcrb.assign(nj, Matrix6x::Zero(6, nv));
  PINOCCHIO_COMPILER_DIAGNOSTIC_PUSH
  PINOCCHIO_COMPILER_DIAGNOSTIC_IGNORED_DEPRECECATED_DECLARATIONS
  d.lastChild.assign(nj, -1);
  PINOCCHIO_COMPILER_DIAGNOSTIC_POP
  d.nvSubtree.assign(nj, 0);
  d.start_idx_v_fromRow.assign(std::size_t(nvx), -1);
  d.end_idx_v_fromRow.assign(std::size_t(nvx), -1);
  d.idx_vExtended_to_idx_v_fromRow.assign(std::size_t(nvx), -1);
  d.U = MatrixXs::Identity(nv, nv);
  d.D = d.Dinv = d.tmp = VectorXs::Zero(nv);
  d.parents_fromRow.assign(std::size_t(nvx), -1);
  d.mimic_parents_fromRow.assign(std::size_t(nvx), -1);
  d.non_mimic_parents_fromRow.assign(std::size_t(nvx), -1);
  d.supports_fromRow.assign(std::size_t(nv), std::vector<int>());
  d.nvSubtree_fromRow.assign(std::size_t(nvx), -1);
  d.J = d.dJ = d.ddJ = Matrix6x::Zero(6, nvx);
  for (auto* m : {&d.psid, &d.psidd, &d.dVdq, &d.dAdq, &d.dAdv}) *m = Matrix6x::Zero(6, nv);
  for (auto* m : {&d.dtau_dq, &d.dtau_dv, &d.ddq_dq, &d.ddq_dv, &d.ddq_dtau})
    *m = RowMatrixXs::Zero(nv, nv);
  d.iMf.assign(nj, Data::SE3::Identity());
  for (auto* c : {&d.com, &d.vcom, &d.acom}) c->assign(nj, Vector3::Zero());
  d.mass.assign(nj, -1.0);
  d.Jcom = Matrix3x::Zero(3, nv);
  d.kinetic_energy = d.potential_energy = d.mechanical_energy = 0.0;
  d.sDUiJt = MatrixXs::Zero(nv, nv);
  d.torque_residual = d.dq_after = VectorXs::Zero(nv);
  d.staticRegressor = Matrix3x::Zero(3, 4 * (model.njoints - 1));
  d.bodyRegressor = Data::BodyRegressorType::Zero();
  d.jointTorqueRegressor = MatrixXs::Zero(nv, 10 * (model.njoints - 1));
  d.kineticEnergyRegressor = d.potentialEnergyRegressor = RowVectorXs::Zero(10 * (model.njoints - 1));
  d.KA.assign(nj, Matrix6x::Zero(6, 0));
  d.LA.assign(nj, MatrixXs::Zero(0, 0));
  d.lA.assign(nj, VectorXs::Zero(0));
  d.lambdaA.assign(nj, VectorXs::Zero(0));
  d.par_cons_ind.assign(nj, 0);
  d.a_bias.assign(nj, Motion::Zero());
  d.KAS.assign(nj, MatrixXs::Zero(0, 0));
  d.kinematic_hessians.resize(6, nv, nv);
  d.kinematic_hessians.setZero();
  d.contact_chol = d.constraint_chol;
  for (auto* m : {&d.extended_motion_propagator, &d.extended_motion_propagator2, &d.spatial_inv_inertia})
    m->assign(nj, Matrix6::Zero());
  d.accumulation_descendant.assign(nj, 0);
  d.accumulation_ancestor.assign(nj, 0);
  d.constraints_supported_dim.assign(nj, 0);
  d.constraints_supported.assign(nj, {});
  d.constraints_on_joint.assign(nj, {});
  d.joint_neighbours.assign(nj, {});
  d.joint_cross_coupling = decltype(d.joint_cross_coupling)(model.njoints, model.njoints);
  d.joint_coupling_info = Data::MatrixXb::Zero(model.njoints, model.njoints);
  d.projected_joint_cross_coupling =
      decltype(d.projected_joint_cross_coupling)(model.njoints, model.njoints);
  const int largest = *std::max_element(model.nvs.begin(), model.nvs.end());
  d.joint_apparent_inertia = Data::DynamicMatrixStack(nj, std::size_t(largest * largest));
  // The constructor's body: joint data, subtrees, the rows' parents and supports.
  d.joints.reserve(nj);
  for (JointIndex i = 0; i < nj; ++i) {
    d.joints.push_back(pinocchio::CreateJointData<double, 0, pinocchio::JointCollectionDefaultTpl>::run(
        model.joints[i]));
    const int joint_nv = model.nvs[i];
    d.joint_apparent_inertia.push_back(joint_nv, joint_nv);
    d.joint_apparent_inertia.back().setZero();
  }
  d.joints_augmented = d.joints;
  PINOCCHIO_COMPILER_DIAGNOSTIC_PUSH
  PINOCCHIO_COMPILER_DIAGNOSTIC_IGNORED_DEPRECECATED_DECLARATIONS
  for (int i = model.njoints - 1; i >= 0; --i) {
    if (d.lastChild[std::size_t(i)] == -1) d.lastChild[std::size_t(i)] = i;
    const JointIndex parent = model.parents[std::size_t(i)];
    d.lastChild[parent] = std::max<int>(d.lastChild[std::size_t(i)], d.lastChild[parent]);
  }
  PINOCCHIO_COMPILER_DIAGNOSTIC_POP
  for (int i = model.njoints - 1; i >= 0; --i) {
    const JointIndex parent = model.parents[std::size_t(i)];
    d.nvSubtree[std::size_t(i)] += model.joints[std::size_t(i)].nv();
    d.nvSubtree[parent] += d.nvSubtree[std::size_t(i)];
  }
  if (!model.mimicking_joints.empty())
    throw std::invalid_argument("the engine takes models without mimic joints");
  for (JointIndex joint = 1; joint < nj; ++joint) {
    const JointIndex parent = model.parents[joint];
    const auto& jmodel = model.joints[joint];
    const int idx_v = jmodel.idx_v(), nvx_j = jmodel.nvExtended(), row = jmodel.idx_vExtended();
    const int parent_row =
        parent > 0 ? model.joints[parent].idx_vExtended() + model.joints[parent].nvExtended() - 1 : -1;
    // Without mimic joints the first non-mimic parent is the parent, and there is no mimic parent.
    d.parents_fromRow[std::size_t(row)] = parent_row;
    d.non_mimic_parents_fromRow[std::size_t(row)] = parent_row;
    d.mimic_parents_fromRow[std::size_t(row)] = -1;
    d.nvSubtree_fromRow[std::size_t(row)] = d.nvSubtree[joint];
    d.start_idx_v_fromRow[std::size_t(idx_v)] = idx_v;
    d.end_idx_v_fromRow[std::size_t(idx_v)] = idx_v + nvx_j - 1;
    d.idx_vExtended_to_idx_v_fromRow[std::size_t(row)] = idx_v;
    for (int k = 1; k < nvx_j; ++k) {
      const std::size_t r = std::size_t(row + k);
      d.parents_fromRow[r] = d.mimic_parents_fromRow[r] = d.non_mimic_parents_fromRow[r] = row + k - 1;
      d.nvSubtree_fromRow[r] = d.nvSubtree[joint] - k;
      d.start_idx_v_fromRow[r] = d.start_idx_v_fromRow[std::size_t(row)];
      d.end_idx_v_fromRow[r] = d.end_idx_v_fromRow[std::size_t(row)];
      d.idx_vExtended_to_idx_v_fromRow[r] = d.idx_vExtended_to_idx_v_fromRow[std::size_t(row)] + k;
    }
  }
  for (JointIndex joint = 1; joint < nj; ++joint) {
    const int nv_j = model.joints[joint].nv(), idx_v = model.joints[joint].idx_v();
    const int parent_row = d.parents_fromRow[std::size_t(idx_v)];
    if (parent_row >= 0) d.supports_fromRow[std::size_t(idx_v)] = d.supports_fromRow[std::size_t(parent_row)];
    d.supports_fromRow[std::size_t(idx_v)].push_back(idx_v);
    for (int k = 1; k < nv_j; ++k) {
      d.supports_fromRow[std::size_t(idx_v + k)] = d.supports_fromRow[std::size_t(idx_v + k - 1)];
      d.supports_fromRow[std::size_t(idx_v + k)].push_back(idx_v + k);
    }
  }
  d.a_gf[0] = -model.gravity;
  if (!model.check(d)) throw std::runtime_error("internal error: the engine's data do not fit the model");
  return d;
}

// ------------------------------------------------------------------ capsules

// Capsule distances between the bounds of rounding: the box of a capsule and
// coal's distance of two capsules are both computed from the placements, each
// within a few units in the last place of the coordinates; culling keeps
// every pair whose box distance is within this margin (times L) of the bound,
// far more than that rounding and far less than any distance that matters.
constexpr double kCullingMargin = 1e-9;

// The links' capsules and the distances between non-adjacent ones.
//
// Pair order: the non-adjacent link pairs (i, j), i < j, ascending; the k-th
// of them is pair k (Clearance::pair, loop.pair_links in Python). Nothing is
// kept per pair: the geometry model holds the capsules alone, and a pair's
// distance is computed when needed by coal's function for two capsules (from
// coal's distance table, as coal::distance and Pinocchio's ComputeDistance
// call it) on one solver, with the request Pinocchio's GeometryData makes.
//
// The smallest distance is culled with axis-aligned boxes (coal::computeBV
// of each capsule at its placement): two capsules are at least as far apart
// as their boxes, and only capsules whose boxes overlap can overlap. A sweep
// along the axis of largest spread visits the boxes sorted by their lower
// ends and stops as soon as the gap along that axis exceeds the bound; a
// pair's distance is computed only if its box distance is within the bound.
// The bound is the smallest distance found so far plus the tie tolerance and
// the culling margin, starting from two pairs computed first: the closest
// pair of the previous call and the pair across the shortest link. Every pair
// within the tie tolerance of the smallest distance is therefore computed,
// and the result is the one all n (n - 3) / 2 distances give: the smallest
// distance, and the first pair in pair order within the tie tolerance of it.
class Capsules {
 public:
  Capsules(const pinocchio::GeometryModel& geometry, const std::vector<int>& links,
           double length_scale, double tie_tolerance)
      : n_(int(links.size())),
        link_(links),
        geometry_of_(links.size(), -1),
        shape_(links.size(), nullptr),
        placement_(links.size()),
        box_(links.size()),
        order_(links.size()),
        request_(true),
        solver_(request_),
        tie_(tie_tolerance * length_scale),
        margin_(kCullingMargin * length_scale) {
    if (int(geometry.ngeoms) != n_)
      throw std::invalid_argument("one capsule per link is needed (capsule_links names their links)");
    for (int g = 0; g < n_; ++g) {
      const int k = link_[g];
      if (k < 0 || k >= n_ || geometry_of_[k] >= 0)
        throw std::invalid_argument("capsule_links must give each link exactly one capsule");
      geometry_of_[k] = g;
      shape_[g] = dynamic_cast<const coal::Capsule*>(geometry.geometryObjects[g].geometry.get());
      if (shape_[g] == nullptr)
        throw std::invalid_argument("every geometry object must be a coal.Capsule");
      order_[g] = g;
    }
    sorted_link_.resize(links.size());
    for (int k = 0; k < 3; ++k) low_[k].resize(links.size()), high_[k].resize(links.size());
    static const coal::DistanceFunctionMatrix table;
    capsule_distance_ = table.distance_matrix[coal::GEOM_CAPSULE][coal::GEOM_CAPSULE];
    if (capsule_distance_ == nullptr)
      throw std::invalid_argument("coal has no capsule-capsule distance");
    int shortest = 0;
    for (int k = 1; k < n_; ++k)
      if (shape_[geometry_of_[k]]->halfLength < shape_[geometry_of_[shortest]]->halfLength)
        shortest = k;
    across_ = ordered((shortest + n_ - 1) % n_, (shortest + 1) % n_);
  }

  int pairs() const { return n_ * (n_ - 3) / 2; }

  // Placements of the capsules (oMg of geometry data updated for a configuration).
  void place(const pinocchio::GeometryData& data) {
    for (int g = 0; g < n_; ++g) {
      placement_[g] = pinocchio::toCoalTransform3s(data.oMg[g]);
      coal::computeBV<coal::AABB, coal::Capsule>(*shape_[g], placement_[g], box_[g]);
    }
  }

  // The smallest distance and the first pair in pair order within the tie
  // tolerance of it, at the placements.
  Clearance closest() {
    found_.clear();
    double best = std::numeric_limits<double>::infinity();
    auto compute = [&](const std::pair<int, int>& p) {
      const double d = distance(p.first, p.second);
      found_.push_back({p, d});
      best = std::min(best, d);
    };
    if (previous_.first >= 0) compute(previous_);
    if (across_ != previous_) compute(across_);
    double bound = best + tie_ + margin_;
    sort_boxes();
    // The boxes in sweep order, one array per axis and side: s the sweep axis.
    const int s = int(axis_), u = (s + 1) % 3, v = (s + 2) % 3;
    const double *ls = low_[s].data(), *hs = high_[s].data(), *lu = low_[u].data(),
                 *hu = high_[u].data(), *lv = low_[v].data(), *hv = high_[v].data();
    for (int a = 0; a < n_; ++a) {
      for (int b = a + 1; b < n_; ++b) {
        // The box distance, axis by axis (sorted: low_s[a] <= low_s[b], so the
        // gap along s is low_s[b] - high_s[a] when positive).
        const double reach = std::max(bound, 0.0);  // boxes at 0 may hold overlapping capsules
        const double gs = ls[b] - hs[a];
        if (gs > reach) break;
        const double gu = std::max(lu[b] - hu[a], lu[a] - hu[b]);
        if (gu > reach) continue;
        const double gv = std::max(lv[b] - hv[a], lv[a] - hv[b]);
        if (gv > reach) continue;
        const double ps = std::max(gs, 0.0), pu = std::max(gu, 0.0), pv = std::max(gv, 0.0);
        if (ps * ps + pu * pu + pv * pv > reach * reach) continue;
        if (adjacent(sorted_link_[a], sorted_link_[b])) continue;
        const std::pair<int, int> p = ordered(sorted_link_[a], sorted_link_[b]);
        if (p == previous_ || p == across_) continue;  // computed first
        const double d = distance(p.first, p.second);
        found_.push_back({p, d});
        if (d < best) best = d, bound = best + tie_ + margin_;
      }
    }
    Clearance c;
    c.distance = best;
    const double tie = best + tie_;
    for (const auto& f : found_) {
      if (f.second <= tie && (c.pair < 0 || pair_index(f.first) < c.pair)) {
        c.pair = pair_index(f.first);
        c.link1 = f.first.first, c.link2 = f.first.second;
      }
    }
    previous_ = {c.link1, c.link2};
    return c;
  }

  // Every pair's distance, in pair order.
  VecX all() {
    VecX out(pairs());
    int k = 0;
    for (int i = 0; i < n_; ++i)
      for (int j = i + 2; j < (i == 0 ? n_ - 1 : n_); ++j) out[k++] = distance(i, j);
    return out;
  }

 private:
  static std::pair<int, int> ordered(int i, int j) { return {std::min(i, j), std::max(i, j)}; }
  bool adjacent(int i, int j) const {
    const int d = std::abs(i - j);
    return d <= 1 || d == n_ - 1;
  }

  // Index of the non-adjacent pair (i, j), i < j, in pair order: row 0 holds
  // j = 2 .. n - 2, row i >= 1 holds j = i + 2 .. n - 1.
  int pair_index(const std::pair<int, int>& p) const {
    const int i = p.first, j = p.second;
    if (i == 0) return j - 2;
    return (n_ - 3) + (i - 1) * (n_ - 2) - (i - 1) * i / 2 + (j - i - 2);
  }

  // coal's distance of the capsules of links i and j (lower geometry index first,
  // as a collision pair of Pinocchio's would have them).
  double distance(int i, int j) {
    int g = geometry_of_[i], h = geometry_of_[j];
    if (g > h) std::swap(g, h);
    result_.clear();
    return capsule_distance_(shape_[g], placement_[g], shape_[h], placement_[h], &solver_, request_,
                             result_);
  }

  // The boxes sorted by their lower ends along the axis of largest spread
  // (insertion sort from the previous order: little changes between calls).
  void sort_boxes() {
    Eigen::Vector3d low = box_[0].min_, high = box_[0].max_;
    for (int g = 1; g < n_; ++g) low = low.cwiseMin(box_[g].min_), high = high.cwiseMax(box_[g].max_);
    (high - low).maxCoeff(&axis_);
    for (int a = 1; a < n_; ++a) {
      const int g = order_[a];
      const double key = box_[g].min_[axis_];
      int b = a;
      for (; b > 0 && box_[order_[b - 1]].min_[axis_] > key; --b) order_[b] = order_[b - 1];
      order_[b] = g;
    }
    for (int a = 0; a < n_; ++a) {
      const coal::AABB& box = box_[order_[a]];
      for (int k = 0; k < 3; ++k) low_[k][a] = box.min_[k], high_[k][a] = box.max_[k];
      sorted_link_[a] = link_[order_[a]];
    }
  }

  int n_;
  std::vector<int> link_, geometry_of_;  // link of each geometry object, and back
  std::vector<const coal::Capsule*> shape_;
  std::vector<coal::Transform3s> placement_;
  std::vector<coal::AABB> box_;
  std::vector<int> order_, sorted_link_;  // geometry objects and their links in sweep order
  std::vector<double> low_[3], high_[3];  // their boxes, by axis
  Eigen::Index axis_ = 0;
  coal::DistanceRequest request_;
  coal::GJKSolver solver_;
  coal::DistanceResult result_;
  coal::DistanceFunctionMatrix::DistanceFunc capsule_distance_ = nullptr;
  double tie_, margin_;
  std::pair<int, int> across_{-1, -1}, previous_{-1, -1};
  std::vector<std::pair<std::pair<int, int>, double>> found_;
};

class Engine {
 public:
  Engine(const pinocchio::Model& model, const pinocchio::FrameAnchorConstraintModel& weld,
         const pinocchio::GeometryModel& geometry, const bp::object& joint_ids,
         const bp::object& capsule_links, int end_effector_frame, double length_scale,
         const Eigen::MatrixXd& limits, const bp::object& active, const Settings& settings)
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
    const int n = int(bp::len(joint_ids));
    if (n < 7) throw std::invalid_argument("a closed chain needs at least 7 joints");
    if (limits.rows() != n || limits.cols() != 2)
      throw std::invalid_argument("limits must be an (n, 2) array");
    if (!(length_scale > 0.0)) throw std::invalid_argument("length_scale must be positive");
    if (end_effector_frame < 0 || end_effector_frame >= int(model_.nframes))
      throw std::invalid_argument("no such end-effector frame");
    for (int i = 0; i < n; ++i) {
      const int j = bp::extract<int>(joint_ids[i]);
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
    std::vector<int> links;
    for (Eigen::Index k = 0; k < bp::len(capsule_links); ++k)
      links.push_back(bp::extract<int>(capsule_links[k]));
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
    for (Eigen::Index k = 0; k < bp::len(active); ++k) {
      const int i = bp::extract<int>(active[k]);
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
  void evaluate(const VecX& angles) {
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
  bool converged() const { return converged(raw_, merit_); }
  bool converged(double raw, double merit) const {
    return raw <= raw_tolerance_ && merit <= s_.tolerance;
  }
  const Vec6& error() const { return weld_data_.constraint_position_error; }

  // d e / d q (6 x n, loop columns) after evaluate: Jlog6((c1Mc2)^-1) J_c.
  const Mat6x& derivative() {
    constraint_jacobian();
    Mat6 jlog;
    pinocchio::Jlog6(weld_data_.c1Mc2.inverse(), jlog);
    de_.noalias() = jlog.lazyProduct(jc_);
    return de_;
  }

  // Its passive columns alone (6 x 6), for the Newton step.
  Mat6 passive_derivative() {
    constraint_jacobian();
    Mat6 jlog;
    pinocchio::Jlog6(weld_data_.c1Mc2.inverse(), jlog);
    return jlog.lazyProduct(columns6(jc_, passive_));
  }

  // The joint Jacobians (data.J) at the evaluated configuration.
  void jacobians() {
    if (!jacobians_fresh_) pinocchio::computeJointJacobians(model_, data_);
    jacobians_fresh_ = true;
  }

  // J_c in loop columns after evaluate.
  const Mat6x& constraint_jacobian() {
    jacobians();
    pin_jc_.setZero(6, model_.nv);
    weld_.jacobian(model_, data_, weld_data_, pin_jc_);
    for (int i = 0; i < n(); ++i) jc_.col(i) = pin_jc_.col(idx_v_[i]);
    return jc_;
  }

  // The paper's loop Jacobian (Eq. 7, (w; v) rows, fixed frame) after evaluate:
  // J = P (-oX_c1) J_c, P the swap of halves.
  const Mat6x& loop_jacobian_here() {
    constraint_jacobian();
    const Mat6 X = weld_data_.oMc1.toActionMatrix();
    loop_.topRows<3>().noalias() = -X.bottomRows<3>().lazyProduct(jc_);
    loop_.bottomRows<3>().noalias() = -X.topRows<3>().lazyProduct(jc_);
    return loop_;
  }

  double normalised_error_here() const {
    const Vec6& e = weld_data_.constraint_position_error;
    return e.head<3>().norm() / scale_ + e.tail<3>().norm();
  }

  // The paper's normalised J_p up to sign and row swap, from d e / d q_p.
  Mat6 paper_passive(const Mat6& jp) const {
    return weights_.asDiagonal() * (weld_data_.oMc1.toActionMatrix() * jp);
  }

  // ---------------------------------------------------------------- Python API

  // The closure error e = log6(c1Mc2), (linear; angular).
  Vec6 closure_error(const VecX& angles) {
    Lock lock(*this);
    evaluate(check(angles));
    return error();
  }

  // |angular error| + |linear error| / L.
  double closure_norm(const VecX& angles) {
    Lock lock(*this);
    evaluate(check(angles));
    return normalised_error_here();
  }

  // The loop Jacobian J (6 x n, Eq. 7) and the normalised closure error at angles.
  LoopJacobian loop_jacobian(const VecX& angles) {
    LoopJacobian r;
    Lock lock(*this);
    evaluate(check(angles));
    r.closure_norm = normalised_error_here();
    r.jacobian = loop_jacobian_here();
    return r;
  }

  // d e / d q in loop columns, (linear; angular) rows.
  Eigen::MatrixXd closure_error_jacobian(const VecX& angles) {
    Lock lock(*this);
    evaluate(check(angles));
    return derivative();
  }

  // Velocity results carry a VelocityStatus (the configuration not closed:
  // normalised error above closure_tolerance; J_p singular: sigma_min /
  // sigma_max at most singular_tolerance; a result not finite: rates too
  // large), with sigma and the normalised closure error.
  VelocityStatus status_of(double norm, double sigma, const VecX& values) const {
    if (!(norm <= s_.closure_tolerance)) return VelocityStatus::not_closed;
    if (!(sigma > s_.singular_tolerance)) return VelocityStatus::singular;
    if (!values.allFinite()) return VelocityStatus::not_finite;
    return VelocityStatus::ok;
  }

  // All joint rates from the active ones (Eq. 10).
  VelocityResult joint_rates(const VecX& angles, const VecX& active_rates) {
    VelocityResult r;
    r.values.resize(n());
    Lock lock(*this);
    evaluate(check(angles));
    r.closure_norm = normalised_error_here();
    r.sigma = rates_here(check_active(active_rates), r.values);
    r.status = status_of(r.closure_norm, r.sigma, r.values);
    return r;
  }

  // The twist (w; v_O) of the end-effector link.
  VelocityResult end_effector_twist(const VecX& angles, const VecX& active_rates) {
    VelocityResult r;
    VecX rates(n());
    Lock lock(*this);
    evaluate(check(angles));
    r.closure_norm = normalised_error_here();
    r.sigma = rates_here(check_active(active_rates), rates);
    r.values = twist_here(rates);
    r.status = status_of(r.closure_norm, r.sigma, rates);
    if (r.status == VelocityStatus::ok && !r.values.allFinite()) r.status = VelocityStatus::not_finite;
    return r;
  }

  // Batches: (k, n) configurations and (k, n - 6) active rates; per row as
  // above, the status as an int array (VelocityStatus values).
  BatchResult joint_rates_batch(const RowMatX& Q, const RowMatX& R) {
    check_batch(Q, R);
    const Eigen::Index k = Q.rows();
    BatchResult b;
    b.values.resize(k, n());
    b.sigma.resize(k), b.closure_norm.resize(k), b.status.resize(k);
    Lock lock(*this);
    VecX row(n());
    for (Eigen::Index t = 0; t < k; ++t) {
      evaluate(Q.row(t).transpose());
      b.closure_norm[t] = normalised_error_here();
      b.sigma[t] = rates_here(R.row(t).transpose(), row);
      b.status[t] = int(status_of(b.closure_norm[t], b.sigma[t], row));
      b.values.row(t) = row.transpose();
    }
    return b;
  }

  BatchResult end_effector_twist_batch(const RowMatX& Q, const RowMatX& R) {
    check_batch(Q, R);
    const Eigen::Index k = Q.rows();
    BatchResult b;
    b.values.resize(k, 6);
    b.sigma.resize(k), b.closure_norm.resize(k), b.status.resize(k);
    Lock lock(*this);
    VecX row(n());
    for (Eigen::Index t = 0; t < k; ++t) {
      evaluate(Q.row(t).transpose());
      b.closure_norm[t] = normalised_error_here();
      b.sigma[t] = rates_here(R.row(t).transpose(), row);
      const Vec6 twist = twist_here(row);
      VelocityStatus status = status_of(b.closure_norm[t], b.sigma[t], row);
      if (status == VelocityStatus::ok && !twist.allFinite()) status = VelocityStatus::not_finite;
      b.status[t] = int(status);
      b.values.row(t) = twist.transpose();
    }
    return b;
  }

  // Damped Newton from a guess (its active angles replaced), or from home
  // moved along its tangent and then from home itself (guess None).
  SolveResult solve(const VecX& actives, const bp::object& guess, int max_iterations) {
    const VecX a = check_active(actives);
    const bool from_home = guess.is_none();
    VecX start;
    if (!from_home) start = check(bp::extract<VecX>(guess)());
    Lock lock(*this);
    return from_home ? solve_from_home(a, max_iterations) : solve_from(a, start, max_iterations);
  }

  // The configuration of a solve from home when it converged with a regular
  // J_p and within the limits, else None (the caller then asks solve() why).
  bp::object close(const VecX& actives) {
    const VecX a = check_active(actives);
    SolveResult r;
    {
      Lock lock(*this);
      r = solve_from_home(a, s_.max_iterations);
    }
    if (!r.converged() || !regular(r)) return bp::object();
    for (int i = 0; i < n(); ++i)
      if (r.angles[i] < low_[i] || r.angles[i] > high_[i]) return bp::object();
    return bp::object(r.angles);
  }

  // Many solves from home: (k, n) angles (NaN rows where no closed
  // configuration with a regular J_p was found) and each one's SolveStatus.
  BatchSolution solve_batch(const RowMatX& A, int max_iterations) {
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

  // Whether J_p is regular at a converged solution: the certified bound, else an SVD.
  bool regular(const SolveResult& r) const {
    return r.sigma_bound > s_.singular_tolerance ||
           sigma_ratio(r.passive_matrix) > s_.singular_tolerance;
  }

  // Every real closed configuration at these actives: the elimination of
  // modes.hpp, each candidate polished by Newton; an attempt whose checks or
  // polishing fail is retried with another first joint and other offsets.
  ModeResult assembly_modes(const VecX& actives) {
    const VecX a = check_active(actives);
    VecX q = VecX::Zero(n());
    for (std::size_t k = 0; k < active_.size(); ++k) q[active_[k]] = a[k];
    Lock lock(*this);
    ModeResult best;
    std::vector<std::string> problems;
    for (int attempt = 0; attempt < eliminator_->attempts(); ++attempt) {
      ModeResult r = polish(eliminator_->run(q, attempt));
      if (r.complete || attempt == 0) best = r;
      best.attempts = attempt + 1;
      if (r.complete) return best;
      if (std::find(problems.begin(), problems.end(), r.problem) == problems.end())
        problems.push_back(r.problem);
    }
    best.problem.clear();
    for (const std::string& p : problems) best.problem += (best.problem.empty() ? "" : "; ") + p;
    return best;
  }

  ModeResult polish(const modes::Elimination& e) {
    ModeResult r;
    r.complex_count = e.complex_count;
    r.real_eigenvalues = e.real_count;
    r.first = e.first;
    r.reversed = e.reversed;
    r.merged = e.merged;
    r.problem = e.problem;
    std::vector<VecX> found;
    std::vector<SolveResult> results;
    std::vector<int> its;
    if (e.problem.empty()) {
      for (const VecX& candidate : e.candidates) {
        VecX angles = candidate;
        bool stagnated = false;
        const int it = newton(angles, s_.max_iterations, false, stagnated);
        if (!converged()) {
          r.problem = "a real eigenvalue did not polish to a closed configuration";
          break;
        }
        double moved = 0.0;
        for (int i = 0; i < n(); ++i) moved = std::max(moved, std::abs(wrap(angles[i] - candidate[i])));
        if (moved > kModePolishDistance) {
          r.problem = "a real eigenvalue polished to a configuration " + std::to_string(moved) +
                      " rad away";
          break;
        }
        for (int k = 0; k < 6; ++k) angles[passive_[k]] = wrap_below(angles[passive_[k]]);
        bool same = false;
        for (const VecX& other : found) {
          double gap = 0.0;
          for (int i = 0; i < n(); ++i) gap = std::max(gap, std::abs(wrap(angles[i] - other[i])));
          same = same || gap <= kModeDistinction;
        }
        if (same) {
          ++r.merged;
          continue;
        }
        SolveResult s;
        VecX kept = angles;
        evaluate(kept);
        finish(s, kept, it, stagnated);
        found.push_back(s.angles);
        results.push_back(s);
        its.push_back(it);
      }
    }
    r.complete = r.problem.empty();
    const int k = int(found.size());
    r.configurations.resize(k, n());
    r.error_norm.resize(k);
    r.sigma.resize(k);
    r.clearance.resize(k);
    r.link1.resize(k);
    r.link2.resize(k);
    r.iterations.resize(k);
    for (int m = 0; m < k; ++m) {
      r.configurations.row(m) = found[m].transpose();
      r.error_norm[m] = results[m].error_norm;
      r.sigma[m] = sigma_ratio(results[m].passive_matrix);
      const Clearance c = measure(found[m]);
      r.clearance[m] = c.distance;
      r.link1[m] = c.link1;
      r.link2[m] = c.link2;
      r.iterations[m] = its[m];
    }
    return r;
  }

  // The smallest clearance between non-adjacent links at angles.
  Clearance clearance(const VecX& angles) {
    Lock lock(*this);
    return measure(check(angles));
  }

  // Every pair's capsule distance at angles (in pair order).
  VecX distances(const VecX& angles) {
    Lock lock(*this);
    place_capsules(check(angles));
    return capsules_->all();
  }

  // The (n, 3) joint positions and the end-effector placement (4 x 4) at angles.
  Placements placements(const VecX& angles) {
    Placements r;
    r.joint_positions.resize(n(), 3);
    Lock lock(*this);
    evaluate(check(angles));
    for (int i = 0; i < n(); ++i)
      r.joint_positions.row(i) = data_.oMi[joint_ids_[i]].translation().transpose();
    r.end_effector = pinocchio::updateFramePlacement(model_, data_, ee_frame_).toHomogeneousMatrix();
    return r;
  }

  // Seconds per call of each primitive of one Newton iteration, at angles
  // (benchmarks/bench_engine.py reports them).
  bp::dict primitive_times(const VecX& angles, int count) {
    if (count < 1) throw std::invalid_argument("count must be at least 1");
    bp::dict out;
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
    for (auto& kv : times) out[kv.first] = kv.second;
    return out;
  }

  // ---------------------------------------------------------------- internals

  struct Lock {
    ReleaseGIL released;  // released first, so that waiting for the mutex lets Python run
    std::lock_guard<std::mutex> guard;
    explicit Lock(Engine& e) : released(), guard(e.mutex_) {}
  };

  // Every input is checked here (size and finiteness): the Python layer passes
  // arrays of the right type straight through and words the error itself.
  const VecX& check(const VecX& angles) const {
    if (angles.size() != n() || !angles.allFinite())
      throw std::invalid_argument("a configuration of n finite angles is needed");
    return angles;
  }
  const VecX& check_active(const VecX& values) const {
    if (values.size() != int(active_.size()) || !values.allFinite())
      throw std::invalid_argument("one finite value per active joint is needed");
    return values;
  }
  void check_batch(const RowMatX& Q, const RowMatX& R) const {
    if (Q.cols() != n() || R.cols() != int(active_.size()) || Q.rows() != R.rows() ||
        !Q.allFinite() || !R.allFinite())
      throw std::invalid_argument("(k, n) configurations and (k, n - 6) finite rates are needed");
  }

  void to_pinocchio(const VecX& angles, VecX& q) const {
    for (int i = 0; i < n(); ++i) {
      if (continuous_[i]) {
        ::sincos(angles[i], &q[idx_q_[i] + 1], &q[idx_q_[i]]);
      } else {
        q[idx_q_[i]] = angles[i];
      }
    }
  }

  Mat6x columns(const Mat6x& m, const std::vector<int>& cols) const {
    Mat6x out(6, cols.size());
    for (std::size_t k = 0; k < cols.size(); ++k) out.col(k) = m.col(cols[k]);
    return out;
  }
  Mat6 columns6(const Mat6x& m, const std::vector<int>& cols) const {
    Mat6 out;
    for (int k = 0; k < 6; ++k) out.col(k) = m.col(cols[k]);
    return out;
  }

  // Joint rates at the evaluated configuration. Returns sigma_min / sigma_max
  // of the normalised J_p when it is at most singular_tolerance (the rates are
  // then NaN) or close to it, else a certified lower bound on it.
  double rates_here(const VecX& active_rates, VecX& rates) {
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

  // The end-effector twist (w; v_O) for joint rates, kinematics evaluated.
  Vec6 twist_here(const VecX& rates) {
    jacobians();
    pin_jee_.setZero(6, model_.nv);
    pinocchio::getFrameJacobian(model_, data_, ee_frame_, pinocchio::WORLD, pin_jee_);
    Vec6 motion = Vec6::Zero();
    for (int i = 0; i < n(); ++i) motion += pin_jee_.col(idx_v_[i]) * rates[i];
    Vec6 twist;
    twist << motion.tail<3>(), motion.head<3>();
    return twist;
  }

  // Damped Newton on the passive joints from angles (evaluated unless told).
  // Returns the iterations; stagnated is set when no step fraction down to
  // min_step reduces the normalised error. The data hold the kinematics of
  // the returned angles.
  int newton(VecX& angles, int max_iterations, bool evaluated, bool& stagnated) {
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

  void finish(SolveResult& r, VecX& angles, int iterations, bool stagnated) {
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

  // (d q_p / d q_a) d (Eq. 10) at the configuration finish() last saw, from
  // the inverse it kept: -J_p^-1 J_a d = -(W X J_p)^-1 (W X J_a d).
  Vec6 tangent_at_solution(const VecX& d) const {
    Vec6 v = Vec6::Zero();
    for (std::size_t k = 0; k < active_.size(); ++k) v.noalias() += jc_.col(active_[k]) * d[k];
    const Vec6 moved = weld_data_.oMc1.toActionMatrix() * v;
    return -(inverse_ * weights_.cwiseProduct(moved));
  }

  SolveResult solve_from(const VecX& a, VecX angles, int max_iterations) {
    for (std::size_t k = 0; k < active_.size(); ++k) angles[active_[k]] = a[k];
    bool stagnated = false;
    const int it = newton(angles, max_iterations, false, stagnated);
    SolveResult r;
    finish(r, angles, it, stagnated);
    return r;
  }

  // The passive angles predicted from home to second order,
  //   q_p(a) = T a + 1/2 sum_k a_k (dT/da_k) a,
  // T the home tangent (Eq. 10) and dT/da_k its derivative, by central
  // differences of the tangent at the closed configurations of the actives
  // +-h e_k (solved once, on first use, from the first-order prediction).
  // The start error is then third order in a: one Newton iteration fewer
  // within +-0.2 rad.
  Vec6 prediction(const VecX& a) {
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

  SolveResult solve_from_home(const VecX& a, int max_iterations) {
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

  // The capsules placed at angles, on data of their own (the solve's data are untouched).
  void place_capsules(const VecX& angles) {
    to_pinocchio(angles, measure_q_);
    pinocchio::forwardKinematics(model_, measure_data_, measure_q_);
    pinocchio::updateGeometryPlacements(model_, measure_data_, geometry_, geometry_data_);
    capsules_->place(geometry_data_);
  }

  // The smallest clearance, with the tie-break of pair order (see Capsules).
  Clearance measure(const VecX& angles) {
    place_capsules(angles);
    return capsules_->closest();
  }

  // A copy without collision pairs: the engine computes the pairs it needs
  // itself, and geometry data would otherwise hold solvers for every pair.
  static pinocchio::GeometryModel without_pairs(const pinocchio::GeometryModel& geometry) {
    pinocchio::GeometryModel copy(geometry);
    copy.removeAllCollisionPairs();
    return copy;
  }

  double diameter_here() const {
    double d = 0.0;
    for (int i = 0; i < n(); ++i)
      for (int j = i + 1; j < n(); ++j)
        d = std::max(d, (data_.oMi[joint_ids_[i]].translation() -
                         data_.oMi[joint_ids_[j]].translation()).norm());
    return d;
  }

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

// ------------------------------------------------------------------ tracker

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

  Tracker(Engine& engine, const VecX& start, bool interference)
      : e(engine), s(engine.settings()), n(engine.n()), na(engine.n() - 6), angles(start),
        check_interference(interference), margin(engine.settings().clearance_margin * engine.scale_) {
    if (check_interference) clearance = e.measure(angles);
    e.evaluate(angles);
    diameter = e.diameter_here();
    refresh();
    set_reference(e.paper_passive(e.columns6(J, e.passive_)));
    const double det = lu.determinant();
    det_sign = det > 0 ? 1.0 : (det < 0 ? -1.0 : 0.0);
  }

  // At a closed configuration Jlog6 is the identity to within the closure
  // error (1e-8 at most), so the tracker's Jacobian is J_c itself.
  void refresh() {
    J = e.constraint_jacobian();
    Ja = e.columns(J, e.active_);
    lu.compute(e.columns6(J, e.passive_));
  }
  void set_reference(const Mat6& jp) {
    Eigen::JacobiSVD<Mat6> svd(jp);
    const Vec6 sv = svd.singularValues();
    reference = jp, s_max = sv[0], s_min = sv[5];
    sigma = s_max > 0.0 ? s_min / s_max : 0.0;
  }
  double reach() const { return s.reach_safety * diameter * (1.0 + 2.0 * turned); }
  double exact_sigma() {
    e.evaluate(angles);
    return sigma_ratio(e.paper_passive(e.columns6(J, e.passive_)));
  }
  bool may_touch(double motion, double share) {
    if (reach() * (since + motion) < share * clearance.distance) return false;
    if (since > 0.0) {
      clearance = e.measure(angles);
      since = 0.0;
      return reach() * motion >= share * clearance.distance;
    }
    return true;
  }
  bool fail(StopCause c, double v = 0.0) {
    cause = c, value = v;
    return false;
  }

  // Move the actives to target on the current branch; false with the cause set if not.
  bool advance(const VecX& target, StopReason& reason, StopCause& inner, double& inner_value) {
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

  bool step(const VecX& goal) {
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

  // Rows first..last-1 of path; stops at the first row not reached.
  TrackResult run(const RowMatX& path, int first, int last) {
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
};

// The Python face of a tracker: it keeps its engine alive and locks it per call.
struct TrackerHandle {
  std::shared_ptr<Engine> engine;
  std::unique_ptr<Tracker> tracker;
  double start_sigma = 0.0;
  Clearance start_clearance;  // measured at the start (infinite without interference checks)
  TrackResult run(const RowMatX& path, int first, int last) {
    if (path.cols() != engine->n() - 6 || !path.allFinite())
      throw std::invalid_argument("(T, n - 6) finite path needed");
    if (first < 0 || last > path.rows() || first > last) throw std::out_of_range("rows");
    Engine::Lock lock(*engine);
    return tracker->run(path, first, last);
  }
  VecX angles() {
    Engine::Lock lock(*engine);
    return tracker->angles;
  }
};

std::shared_ptr<TrackerHandle> make_tracker(const std::shared_ptr<Engine>& engine,
                                            const VecX& start, bool check_interference) {
  auto handle = std::make_shared<TrackerHandle>();
  handle->engine = engine;
  {
    Engine::Lock lock(*engine);
    handle->tracker.reset(new Tracker(*engine, engine->check(start), check_interference));
    handle->start_sigma = handle->tracker->sigma;
    handle->start_clearance = handle->tracker->clearance;
  }
  return handle;
}

// ------------------------------------------------------------------ branch solve

#include "branch.hpp"
#include "dynamics.hpp"

// ------------------------------------------------------------------ bindings

std::shared_ptr<Engine> make_engine(const pinocchio::Model& model,
                                    const pinocchio::FrameAnchorConstraintModel& weld,
                                    const pinocchio::GeometryModel& geometry,
                                    const bp::object& joint_ids, const bp::object& capsule_links,
                                    int end_effector_frame, double length_scale,
                                    const Eigen::MatrixXd& limits, const bp::object& active,
                                    const Settings& settings) {
  return std::make_shared<Engine>(model, weld, geometry, joint_ids, capsule_links,
                                  end_effector_frame, length_scale, limits, active, settings);
}

void translate_invalid(const std::invalid_argument& error) {
  PyErr_SetString(PyExc_ValueError, error.what());
}

#define FIELD(name) .def_readwrite(#name, &Settings::name)

}  // namespace lkm

BOOST_PYTHON_MODULE(_engine) {
  using namespace lkm;
  eigenpy::enableEigenPy();
  eigenpy::enableEigenPySpecific<Mat6>();
  eigenpy::enableEigenPySpecific<RowMatX>();
  eigenpy::enableEigenPySpecific<Eigen::VectorXi>();
  eigenpy::enableEigenPySpecific<Eigen::Matrix<double, 6, Eigen::Dynamic>>();
  bp::register_exception_translator<std::invalid_argument>(&translate_invalid);

  bp::scope().attr("PINOCCHIO_VERSION") = std::string(PINOCCHIO_VERSION);

  bp::class_<Settings>("Settings", "Every constant of the closure solve and the tracker.")
      FIELD(tolerance) FIELD(rounding_floor) FIELD(max_iterations) FIELD(armijo) FIELD(min_step)
      FIELD(singular_tolerance) FIELD(closure_tolerance) FIELD(corrector_iterations) FIELD(chord_iterations)
      FIELD(chord_contraction) FIELD(max_joint_step) FIELD(reach_safety) FIELD(remeasure_turn)
      FIELD(predicted_share) FIELD(clearance_margin) FIELD(max_halvings)
      FIELD(track_singular_tolerance) FIELD(near_singular) FIELD(correction_ratio)
      FIELD(absolute_step) FIELD(tie_tolerance) FIELD(branch_reach) FIELD(branch_residual)
      FIELD(continuation_step) FIELD(max_line);

  bp::enum_<SolveStatus>("SolveStatus")
      .value("CONVERGED", SolveStatus::converged)
      .value("BUDGET", SolveStatus::budget)
      .value("STAGNATED", SolveStatus::stagnated)
      .value("SINGULAR", SolveStatus::singular);
  bp::enum_<StopReason>("StopReason")
      .value("NONE", StopReason::none)
      .value("SINGULARITY", StopReason::singularity)
      .value("INTERFERENCE", StopReason::interference)
      .value("JOINT_LIMIT", StopReason::joint_limit)
      .value("NO_CONVERGENCE", StopReason::no_convergence);
  bp::enum_<StopCause>("StopCause")
      .value("NONE", StopCause::none)
      .value("SIGMA", StopCause::sigma)
      .value("DETERMINANT", StopCause::determinant)
      .value("CLEARANCE", StopCause::clearance)
      .value("LIMIT", StopCause::limit)
      .value("CORRECTOR", StopCause::corrector)
      .value("JOINT_STEP", StopCause::joint_step)
      .value("BRANCH", StopCause::branch);

#define MODE_ARRAY(name) .add_property(#name, bp::make_getter(&ModeResult::name, bp::return_value_policy<bp::return_by_value>()))
  bp::class_<ModeResult>("ModeResult", bp::no_init)
      MODE_ARRAY(configurations) MODE_ARRAY(error_norm) MODE_ARRAY(sigma) MODE_ARRAY(clearance)
      MODE_ARRAY(link1) MODE_ARRAY(link2) MODE_ARRAY(iterations)
      .def_readonly("complex_count", &ModeResult::complex_count)
      .def_readonly("real_eigenvalues", &ModeResult::real_eigenvalues)
      .def_readonly("merged", &ModeResult::merged)
      .def_readonly("complete", &ModeResult::complete)
      .def_readonly("problem", &ModeResult::problem)
      .def_readonly("first", &ModeResult::first)
      .def_readonly("reversed", &ModeResult::reversed)
      .def_readonly("attempts", &ModeResult::attempts);
#undef MODE_ARRAY

  bp::enum_<VelocityStatus>("VelocityStatus")
      .value("OK", VelocityStatus::ok)
      .value("NOT_CLOSED", VelocityStatus::not_closed)
      .value("SINGULAR", VelocityStatus::singular)
      .value("NOT_FINITE", VelocityStatus::not_finite);

  bp::class_<VelocityResult>("VelocityResult", bp::no_init)
      .add_property("values", bp::make_getter(&VelocityResult::values, bp::return_value_policy<bp::return_by_value>()))
      .def_readonly("status", &VelocityResult::status)
      .def_readonly("sigma", &VelocityResult::sigma)
      .def_readonly("closure_norm", &VelocityResult::closure_norm)
      .add_property("ok", &VelocityResult::ok);

  bp::class_<BatchResult>("BatchResult", bp::no_init)
      .add_property("values", bp::make_getter(&BatchResult::values, bp::return_value_policy<bp::return_by_value>()))
      .add_property("status", bp::make_getter(&BatchResult::status, bp::return_value_policy<bp::return_by_value>()))
      .add_property("sigma", bp::make_getter(&BatchResult::sigma, bp::return_value_policy<bp::return_by_value>()))
      .add_property("closure_norm", bp::make_getter(&BatchResult::closure_norm, bp::return_value_policy<bp::return_by_value>()));

  bp::class_<LoopJacobian>("LoopJacobian", bp::no_init)
      .add_property("jacobian", bp::make_getter(&LoopJacobian::jacobian, bp::return_value_policy<bp::return_by_value>()))
      .def_readonly("closure_norm", &LoopJacobian::closure_norm);

  bp::class_<Placements>("Placements", bp::no_init)
      .add_property("joint_positions", bp::make_getter(&Placements::joint_positions, bp::return_value_policy<bp::return_by_value>()))
      .add_property("end_effector", bp::make_getter(&Placements::end_effector, bp::return_value_policy<bp::return_by_value>()));

  bp::class_<BatchSolution>("BatchSolution", bp::no_init)
      .add_property("configurations", bp::make_getter(&BatchSolution::configurations, bp::return_value_policy<bp::return_by_value>()))
      .add_property("status", bp::make_getter(&BatchSolution::status, bp::return_value_policy<bp::return_by_value>()))
      .add_property("iterations", bp::make_getter(&BatchSolution::iterations, bp::return_value_policy<bp::return_by_value>()));

  bp::class_<Clearance>("Clearance", bp::no_init)
      .def_readonly("distance", &Clearance::distance)
      .def_readonly("pair", &Clearance::pair)
      .def_readonly("link1", &Clearance::link1)
      .def_readonly("link2", &Clearance::link2);

  bp::class_<SolveResult>("SolveResult", bp::no_init)
      .add_property("angles", bp::make_getter(&SolveResult::angles, bp::return_value_policy<bp::return_by_value>()))
      .def_readonly("iterations", &SolveResult::iterations)
      .def_readonly("error_norm", &SolveResult::error_norm)
      .def_readonly("normalised_error", &SolveResult::normalised_error)
      .def_readonly("status", &SolveResult::status)
      .def_readonly("sigma_bound", &SolveResult::sigma_bound)
      .add_property("passive_matrix", bp::make_getter(&SolveResult::passive_matrix, bp::return_value_policy<bp::return_by_value>()))
      .add_property("converged", &SolveResult::converged);

  bp::class_<TrackResult>("TrackResult", bp::no_init)
      .add_property("configurations", bp::make_getter(&TrackResult::configurations, bp::return_value_policy<bp::return_by_value>()))
      .def_readonly("rows", &TrackResult::rows)
      .def_readonly("reason", &TrackResult::reason)
      .def_readonly("cause", &TrackResult::cause)
      .def_readonly("inner", &TrackResult::inner)
      .def_readonly("value", &TrackResult::value)
      .def_readonly("inner_value", &TrackResult::inner_value)
      .def_readonly("joint", &TrackResult::joint)
      .def_readonly("joint_value", &TrackResult::joint_value)
      .add_property("clearance", bp::make_getter(&TrackResult::clearance, bp::return_value_policy<bp::return_by_value>()))
      .add_property("last_configuration", bp::make_getter(&TrackResult::last_configuration, bp::return_value_policy<bp::return_by_value>()))
      .def_readonly("sigma", &TrackResult::sigma)
      .add_property("stopped", &TrackResult::stopped);

  bind_branch();
  bind_dynamics();

  bp::class_<TrackerHandle, std::shared_ptr<TrackerHandle>, boost::noncopyable>("Tracker", bp::no_init)
      .def("run", &TrackerHandle::run, (bp::arg("path"), bp::arg("first"), bp::arg("last")),
           "Track rows first..last-1 of a (T, n - 6) path of active angles.")
      .def_readonly("start_sigma", &TrackerHandle::start_sigma)
      .add_property("start_clearance", bp::make_getter(&TrackerHandle::start_clearance, bp::return_value_policy<bp::return_by_value>()))
      .add_property("angles", &TrackerHandle::angles);

  bp::class_<Engine, std::shared_ptr<Engine>, boost::noncopyable>(
      "Engine", "The closure engine of one manipulator and actuation.", bp::no_init)
      .def("__init__", bp::make_constructor(&make_engine, bp::default_call_policies(),
                                            (bp::arg("model"), bp::arg("weld"), bp::arg("geometry"),
                                             bp::arg("joint_ids"), bp::arg("capsule_links"),
                                             bp::arg("end_effector_frame"), bp::arg("length_scale"),
                                             bp::arg("limits"), bp::arg("active"),
                                             bp::arg("settings"))))
      .add_property("settings", bp::make_function(&Engine::settings, bp::return_value_policy<bp::copy_const_reference>()))
      .add_property("raw_tolerance", &Engine::raw_tolerance)
      .def("closure_error", &Engine::closure_error)
      .def("closure_norm", &Engine::closure_norm)
      .def("loop_jacobian", &Engine::loop_jacobian)
      .def("closure_error_jacobian", &Engine::closure_error_jacobian)
      .def("joint_rates", &Engine::joint_rates)
      .def("end_effector_twist", &Engine::end_effector_twist)
      .def("joint_rates_batch", &Engine::joint_rates_batch)
      .def("end_effector_twist_batch", &Engine::end_effector_twist_batch)
      .def("solve", &Engine::solve, (bp::arg("actives"), bp::arg("guess"), bp::arg("max_iterations")))
      .def("close", &Engine::close)
      .def("solve_batch", &Engine::solve_batch)
      .def("regular", &Engine::regular)
      .def("clearance", &Engine::clearance)
      .def("distances", &Engine::distances)
      .def("placements", &Engine::placements)
      .def("primitive_times", &Engine::primitive_times)
      .def("assembly_modes", &Engine::assembly_modes)
      .def("solve_branch", &engine_solve_branch,
           (bp::arg("self"), bp::arg("actives"), bp::arg("guess"), bp::arg("check_interference")))
      .def("close_on_branch", &engine_close_on_branch)
      .def("solve_branch_batch", &engine_solve_branch_batch,
           (bp::arg("self"), bp::arg("actives"), bp::arg("guess"), bp::arg("check_interference")))
      .def("simulate", &engine_simulate,
           (bp::arg("self"), bp::arg("dynamics"), bp::arg("q0"), bp::arg("v0"), bp::arg("columns"),
            bp::arg("constant"), bp::arg("law"), bp::arg("t0"), bp::arg("dt"), bp::arg("steps"),
            bp::arg("check_interference"), bp::arg("switch_below"), bp::arg("singular_sigma"),
            bp::arg("stage_iterations")))
      .def("inverse_rows", &engine_inverse_rows,
           (bp::arg("self"), bp::arg("dynamics"), bp::arg("Q"), bp::arg("V"), bp::arg("A")))
      .def("accelerations", &dynamics_accelerations,
           (bp::arg("self"), bp::arg("dynamics"), bp::arg("q"), bp::arg("v"), bp::arg("tau")));

  bp::def("tracker", &make_tracker, (bp::arg("engine"), bp::arg("start"), bp::arg("check_interference")),
          "A continuation from a closed configuration (see Tracker.run).");
}
