// The branch solve: Engine.solve_branch, close_on_branch and solve_branch_batch.

#include "expose.hpp"
#include "lkm/branch.hpp"

namespace lkm {
namespace python {

namespace {

BranchResult solve_branch_of(Engine& e, const VecX& actives, const bp::object& guess,
                             bool interference) {
  const Optional start(guess);
  ReleaseGIL released;
  return solve_branch(e, actives, start.get(), interference);
}

// The answer from home without interference checks, or the result saying why not.
bp::object close_on_branch(Engine& e, const VecX& actives) {
  BranchResult b;
  bool ok;
  {
    ReleaseGIL released;
    b = solve_branch(e, actives, nullptr, false);
    ok = answered(e, b);
  }
  return ok ? bp::object(b.solve.angles) : bp::object(b);
}

BranchBatch solve_branch_batch_of(Engine& e, const RowMatX& A, const bp::object& guess,
                                  bool interference) {
  const Optional start(guess);
  ReleaseGIL released;
  return solve_branch_batch(e, A, start.get(), interference);
}

}  // namespace

void expose_branch(EngineClass& engine) {
  bp::enum_<BranchPath>("BranchPath")
      .value("NEWTON", BranchPath::newton)
      .value("CONTINUATION", BranchPath::continuation)
      .value("STOPPED", BranchPath::stopped)
      .value("NOT_CLOSED", BranchPath::not_closed)
      .value("TOO_LONG", BranchPath::too_long);

  bp::class_<BranchResult> result("BranchResult", bp::no_init);
  readonly(result, "path", &BranchResult::path, "solve", &BranchResult::solve, "track",
           &BranchResult::track, "tracked", &BranchResult::tracked, "start", &BranchResult::start,
           "line", &BranchResult::line, "fraction", &BranchResult::fraction, "fast_tried",
           &BranchResult::fast_tried, "fast_iterations", &BranchResult::fast_iterations,
           "residual", &BranchResult::residual, "det_same", &BranchResult::det_same);
  result.add_property("ok", &BranchResult::ok);

  bp::class_<BranchBatch> batch("BranchBatch", bp::no_init);
  readonly(batch, "configurations", &BranchBatch::configurations, "path", &BranchBatch::path, "ok",
           &BranchBatch::ok, "first_failure", &BranchBatch::first_failure, "failure",
           &BranchBatch::failure);

  engine
      .def("solve_branch", &solve_branch_of,
           (bp::arg("self"), bp::arg("actives"), bp::arg("guess"), bp::arg("check_interference")))
      .def("close_on_branch", &close_on_branch)
      .def("solve_branch_batch", &solve_branch_batch_of,
           (bp::arg("self"), bp::arg("actives"), bp::arg("guess"), bp::arg("check_interference")));
}

}  // namespace python
}  // namespace lkm
