// What the model layer asks of the engine when it builds a loop model: the
// neutral placements of a tree and the home clearance of its capsules.

#include "expose.hpp"
#include "lkm/capsules.hpp"
#include "lkm/lean_data.hpp"

namespace lkm {
namespace python {

namespace {

// (placements, subspaces): a list of pin.SE3 oMi and an (njoints, 6) array of
// each joint's first motion-subspace column, at the neutral configuration.
bp::tuple neutral_kinematics_of(const pinocchio::Model& model) {
  NeutralKinematics k;
  {
    ReleaseGIL released;
    k = neutral_kinematics(model);
  }
  bp::list placements;
  RowMatX subspaces(Eigen::Index(k.subspaces.size()), 6);
  for (std::size_t j = 0; j < k.placements.size(); ++j) {
    placements.append(k.placements[j]);
    subspaces.row(Eigen::Index(j)) = k.subspaces[j].transpose();
  }
  return bp::make_tuple(placements, subspaces);
}

Clearance neutral_clearance_of(const pinocchio::Model& model,
                               const pinocchio::GeometryModel& geometry,
                               const bp::object& capsule_links, double length_scale,
                               double tie_tolerance) {
  const std::vector<int> links = to_ints(capsule_links);
  ReleaseGIL released;
  return neutral_clearance(model, geometry, links, length_scale, tie_tolerance);
}

}  // namespace

void expose_model() {
  bp::def("neutral_kinematics", &neutral_kinematics_of, (bp::arg("model")),
          "Each joint's oMi and first motion-subspace column at the neutral configuration.");
  bp::def("neutral_clearance", &neutral_clearance_of,
          (bp::arg("model"), bp::arg("geometry"), bp::arg("capsule_links"),
           bp::arg("length_scale"), bp::arg("tie_tolerance")),
          "The smallest distance between non-adjacent capsules at the neutral configuration.");
}

}  // namespace python
}  // namespace lkm
