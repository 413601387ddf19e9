// The engine's results: plain structs of Eigen arrays and numbers.

#pragma once

#include <limits>
#include <string>

#include "lkm/fwd.hpp"
#include "lkm/settings.hpp"

namespace lkm {

struct Clearance {
  double distance = std::numeric_limits<double>::infinity();
  int pair = -1;  // index of the pair in pair order (links (i, j), i < j, ascending)
  int link1 = -1, link2 = -1;
};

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

}  // namespace lkm
