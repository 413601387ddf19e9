// Closed-loop dynamics: the Dynamics holder and Engine.simulate,
// inverse_rows and accelerations.

#include "expose.hpp"
#include "lkm/dynamics.hpp"

namespace lkm {
namespace python {

namespace {

std::shared_ptr<Dynamics> make_dynamics(const pinocchio::Model& model,
                                        const pinocchio::RigidConstraintModel& weld,
                                        double accuracy, double mu, int max_iterations) {
  return std::make_shared<Dynamics>(model, weld, accuracy, mu, max_iterations);
}

// The law is a Python callable (or None), called with the GIL taken for the
// call; its exceptions propagate out of simulate.
SimChunk simulate_of(Engine& e, Dynamics& d, const VecX& q0, const VecX& v0,
                     const bp::object& columns, const VecX& constant, const bp::object& law,
                     double t0, double h, int steps, bool check_interference, double switch_below,
                     double singular_sigma, int stage_iterations) {
  TorqueLaw torque;
  torque.columns = to_ints(columns);
  torque.constant = constant;
  if (!law.is_none()) {
    const bp::object* callable = &law;  // outlives the simulation (this frame holds it)
    torque.law = [callable](double t, const VecX& q, const VecX& v) -> VecX {
      struct Gil {
        PyGILState_STATE state = PyGILState_Ensure();
        ~Gil() { PyGILState_Release(state); }
      } gil;
      const bp::object result = (*callable)(t, q, v);
      return bp::extract<VecX>(result)();
    };
  }
  ReleaseGIL released;
  return simulate(e, d, q0, v0, torque, t0, h, steps, check_interference, switch_below,
                  singular_sigma, stage_iterations);
}

}  // namespace

void expose_dynamics(EngineClass& engine) {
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

  bp::class_<SimChunk> chunk("SimChunk", bp::no_init);
  readonly(chunk, "rows", &SimChunk::rows, "Q", &SimChunk::Q, "V", &SimChunk::V, "T", &SimChunk::T,
           "kinetic", &SimChunk::kinetic, "potential", &SimChunk::potential, "closure",
           &SimChunk::closure, "clearance", &SimChunk::clearance, "status", &SimChunk::status,
           "sigma", &SimChunk::sigma, "value", &SimChunk::value, "joint", &SimChunk::joint);

  bp::class_<InverseRows> rows("InverseRows", bp::no_init);
  readonly(rows, "status", &InverseRows::status, "sigma", &InverseRows::sigma, "closure_norm",
           &InverseRows::closure_norm, "torques", &InverseRows::torques, "force",
           &InverseRows::force, "moment", &InverseRows::moment);

  engine
      .def("simulate", &simulate_of,
           (bp::arg("self"), bp::arg("dynamics"), bp::arg("q0"), bp::arg("v0"), bp::arg("columns"),
            bp::arg("constant"), bp::arg("law"), bp::arg("t0"), bp::arg("dt"), bp::arg("steps"),
            bp::arg("check_interference"), bp::arg("switch_below"), bp::arg("singular_sigma"),
            bp::arg("stage_iterations")))
      .def("inverse_rows", without_gil<&inverse_rows>,
           (bp::arg("self"), bp::arg("dynamics"), bp::arg("Q"), bp::arg("V"), bp::arg("A")))
      .def("accelerations", without_gil<&accelerations>,
           (bp::arg("self"), bp::arg("dynamics"), bp::arg("q"), bp::arg("v"), bp::arg("tau")));
}

}  // namespace python
}  // namespace lkm
