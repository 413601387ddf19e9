// The compiled module lkm_pin.engine._engine: the engine's Python face.

#include <string>

#include "expose.hpp"

namespace lkm {
namespace python {

std::vector<int> to_ints(const bp::object& sequence) {
  std::vector<int> out;
  const Eigen::Index n = bp::len(sequence);
  out.reserve(std::size_t(n));
  for (Eigen::Index k = 0; k < n; ++k) out.push_back(bp::extract<int>(sequence[k]));
  return out;
}

namespace {
void translate_invalid(const std::invalid_argument& error) {
  PyErr_SetString(PyExc_ValueError, error.what());
}
}  // namespace

}  // namespace python
}  // namespace lkm

BOOST_PYTHON_MODULE(_engine) {
  using namespace lkm;
  using namespace lkm::python;
  eigenpy::enableEigenPy();
  eigenpy::enableEigenPySpecific<Mat6>();
  eigenpy::enableEigenPySpecific<RowMatX>();
  eigenpy::enableEigenPySpecific<Eigen::VectorXi>();
  eigenpy::enableEigenPySpecific<Mat6x>();
  bp::register_exception_translator<std::invalid_argument>(&translate_invalid);
  bp::scope().attr("PINOCCHIO_VERSION") = std::string(PINOCCHIO_VERSION);

  expose_settings();
  expose_results();
  expose_model();
  EngineClass engine = expose_engine();
  expose_branch(engine);
  expose_dynamics(engine);
  expose_tracker();
}
