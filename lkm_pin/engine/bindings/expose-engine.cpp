// The Engine: construction from Pinocchio's Python objects, and its operations.

#include "expose.hpp"

namespace lkm {
namespace python {

namespace {

std::shared_ptr<Engine> make_engine(const pinocchio::Model& model,
                                    const pinocchio::FrameAnchorConstraintModel& weld,
                                    const pinocchio::GeometryModel& geometry,
                                    const bp::object& joint_ids, const bp::object& capsule_links,
                                    int end_effector_frame, double length_scale,
                                    const Eigen::MatrixXd& limits, const bp::object& active,
                                    const Settings& settings) {
  return std::make_shared<Engine>(model, weld, geometry, to_ints(joint_ids), to_ints(capsule_links),
                                  end_effector_frame, length_scale, limits, to_ints(active),
                                  settings);
}

SolveResult solve(Engine& e, const VecX& actives, const bp::object& guess, int max_iterations) {
  const Optional start(guess);
  ReleaseGIL released;
  return e.solve(actives, start.get(), max_iterations);
}

// The angles, or None (the caller then asks solve() why).
bp::object close(Engine& e, const VecX& actives) {
  std::optional<VecX> angles;
  {
    ReleaseGIL released;
    angles = e.close(actives);
  }
  return angles ? bp::object(*angles) : bp::object();
}

bp::dict primitive_times(Engine& e, const VecX& angles, int count) {
  std::vector<std::pair<std::string, double>> times;
  {
    ReleaseGIL released;
    times = e.primitive_times(angles, count);
  }
  bp::dict out;
  for (const auto& kv : times) out[kv.first] = kv.second;
  return out;
}

}  // namespace

EngineClass expose_engine() {
  EngineClass engine("Engine", "The closure engine of one manipulator and actuation.", bp::no_init);
  engine
      .def("__init__", bp::make_constructor(&make_engine, bp::default_call_policies(),
                                            (bp::arg("model"), bp::arg("weld"), bp::arg("geometry"),
                                             bp::arg("joint_ids"), bp::arg("capsule_links"),
                                             bp::arg("end_effector_frame"), bp::arg("length_scale"),
                                             bp::arg("limits"), bp::arg("active"),
                                             bp::arg("settings"))))
      .add_property("settings", bp::make_function(&Engine::settings,
                                                  bp::return_value_policy<bp::copy_const_reference>()))
      .add_property("raw_tolerance", &Engine::raw_tolerance)
      .def("closure_error", without_gil<&Engine::closure_error>)
      .def("closure_norm", without_gil<&Engine::closure_norm>)
      .def("loop_jacobian", without_gil<&Engine::loop_jacobian>)
      .def("closure_error_jacobian", without_gil<&Engine::closure_error_jacobian>)
      .def("joint_rates", without_gil<&Engine::joint_rates>)
      .def("end_effector_twist", without_gil<&Engine::end_effector_twist>)
      .def("joint_rates_batch", without_gil<&Engine::joint_rates_batch>)
      .def("end_effector_twist_batch", without_gil<&Engine::end_effector_twist_batch>)
      .def("solve", &solve, (bp::arg("self"), bp::arg("actives"), bp::arg("guess"), bp::arg("max_iterations")))
      .def("close", &close)
      .def("solve_batch", without_gil<&Engine::solve_batch>)
      .def("regular", &Engine::regular)
      .def("clearance", without_gil<&Engine::clearance>)
      .def("distances", without_gil<&Engine::distances>)
      .def("placements", without_gil<&Engine::placements>)
      .def("primitive_times", &primitive_times)
      .def("assembly_modes", without_gil<&Engine::assembly_modes>);
  return engine;
}

}  // namespace python
}  // namespace lkm
