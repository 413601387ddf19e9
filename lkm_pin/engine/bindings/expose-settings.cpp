// Settings and the enums of the outcomes.

#include "expose.hpp"
#include "lkm/settings.hpp"

namespace lkm {
namespace python {

void expose_settings() {
  bp::class_<Settings> settings("Settings", "Every constant of the closure solve and the tracker.");
  readwrite(settings, "tolerance", &Settings::tolerance, "rounding_floor", &Settings::rounding_floor,
            "max_iterations", &Settings::max_iterations, "armijo", &Settings::armijo, "min_step",
            &Settings::min_step, "singular_tolerance", &Settings::singular_tolerance,
            "closure_tolerance", &Settings::closure_tolerance, "corrector_iterations",
            &Settings::corrector_iterations, "chord_iterations", &Settings::chord_iterations,
            "chord_contraction", &Settings::chord_contraction, "max_joint_step",
            &Settings::max_joint_step, "reach_safety", &Settings::reach_safety, "remeasure_turn",
            &Settings::remeasure_turn, "predicted_share", &Settings::predicted_share,
            "clearance_margin", &Settings::clearance_margin, "max_halvings",
            &Settings::max_halvings, "track_singular_tolerance",
            &Settings::track_singular_tolerance, "near_singular", &Settings::near_singular,
            "correction_ratio", &Settings::correction_ratio, "absolute_step",
            &Settings::absolute_step, "tie_tolerance", &Settings::tie_tolerance, "branch_reach",
            &Settings::branch_reach, "branch_residual", &Settings::branch_residual,
            "continuation_step", &Settings::continuation_step, "max_line", &Settings::max_line);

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
  bp::enum_<VelocityStatus>("VelocityStatus")
      .value("OK", VelocityStatus::ok)
      .value("NOT_CLOSED", VelocityStatus::not_closed)
      .value("SINGULAR", VelocityStatus::singular)
      .value("NOT_FINITE", VelocityStatus::not_finite);
}

}  // namespace python
}  // namespace lkm
