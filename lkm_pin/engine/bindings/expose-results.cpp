// The results of the engine's kinematics, solves and assembly modes.

#include "expose.hpp"
#include "lkm/results.hpp"

namespace lkm {
namespace python {

void expose_results() {
  bp::class_<Clearance> clearance("Clearance", bp::no_init);
  readonly(clearance, "distance", &Clearance::distance, "pair", &Clearance::pair, "link1",
           &Clearance::link1, "link2", &Clearance::link2);

  bp::class_<VelocityResult> velocity("VelocityResult", bp::no_init);
  readonly(velocity, "values", &VelocityResult::values, "status", &VelocityResult::status, "sigma",
           &VelocityResult::sigma, "closure_norm", &VelocityResult::closure_norm);
  velocity.add_property("ok", &VelocityResult::ok);

  bp::class_<BatchResult> batch("BatchResult", bp::no_init);
  readonly(batch, "values", &BatchResult::values, "status", &BatchResult::status, "sigma",
           &BatchResult::sigma, "closure_norm", &BatchResult::closure_norm);

  bp::class_<LoopJacobian> loop("LoopJacobian", bp::no_init);
  readonly(loop, "jacobian", &LoopJacobian::jacobian, "closure_norm", &LoopJacobian::closure_norm);

  bp::class_<Placements> placements("Placements", bp::no_init);
  readonly(placements, "joint_positions", &Placements::joint_positions, "end_effector",
           &Placements::end_effector);

  bp::class_<BatchSolution> solutions("BatchSolution", bp::no_init);
  readonly(solutions, "configurations", &BatchSolution::configurations, "status",
           &BatchSolution::status, "iterations", &BatchSolution::iterations);

  bp::class_<SolveResult> solve("SolveResult", bp::no_init);
  readonly(solve, "angles", &SolveResult::angles, "iterations", &SolveResult::iterations,
           "error_norm", &SolveResult::error_norm, "normalised_error",
           &SolveResult::normalised_error, "status", &SolveResult::status, "sigma_bound",
           &SolveResult::sigma_bound, "passive_matrix", &SolveResult::passive_matrix);
  solve.add_property("converged", &SolveResult::converged);

  bp::class_<TrackResult> track("TrackResult", bp::no_init);
  readonly(track, "configurations", &TrackResult::configurations, "rows", &TrackResult::rows,
           "reason", &TrackResult::reason, "cause", &TrackResult::cause, "inner",
           &TrackResult::inner, "value", &TrackResult::value, "inner_value",
           &TrackResult::inner_value, "joint", &TrackResult::joint, "joint_value",
           &TrackResult::joint_value, "clearance", &TrackResult::clearance, "last_configuration",
           &TrackResult::last_configuration, "sigma", &TrackResult::sigma);
  track.add_property("stopped", &TrackResult::stopped);

  bp::class_<ModeResult> modes("ModeResult", bp::no_init);
  readonly(modes, "configurations", &ModeResult::configurations, "error_norm",
           &ModeResult::error_norm, "sigma", &ModeResult::sigma, "clearance",
           &ModeResult::clearance, "link1", &ModeResult::link1, "link2", &ModeResult::link2,
           "iterations", &ModeResult::iterations, "complex_count", &ModeResult::complex_count,
           "real_eigenvalues", &ModeResult::real_eigenvalues, "merged", &ModeResult::merged,
           "complete", &ModeResult::complete, "problem", &ModeResult::problem, "first",
           &ModeResult::first, "reversed", &ModeResult::reversed, "attempts",
           &ModeResult::attempts);
}

}  // namespace python
}  // namespace lkm
