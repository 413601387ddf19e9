// Pinocchio data without the second-order dynamics derivatives, and the
// placements a model's joints have at its neutral configuration.

#pragma once

#include <vector>

#include <pinocchio/multibody.hpp>

#include "lkm/fwd.hpp"

namespace lkm {

// Pinocchio's Data of a model without the second-order derivatives of the
// inverse dynamics. DataTpl(model) allocates and zeroes four nv x nv x nv
// tensors (d2tau_dqdq, d2tau_dvdv, d2tau_dqdv, d2tau_dadq: 2 GB at nv = 400,
// far more than all the rest), which only computeRNEASecondOrderDerivatives
// uses; the engine never calls it. This sets every other member as
// DataTpl(model) of Pinocchio 4.1 does (the release the engine is built
// against, which the import checks) and leaves those four empty;
// model.check(data) is checked on the result.
//
// Throws std::invalid_argument for a model with mimic joints.
pinocchio::Data lean_data(const pinocchio::Model& model);

// Each joint's world placement oMi and the first column of its motion
// subspace (local frame, (v; w)) at pinocchio::neutral(model): what
// forwardKinematics leaves in data.oMi and data.joints[j].S(), computed on
// lean data. Index 0 is the universe (identity, zero subspace).
struct NeutralKinematics {
  std::vector<pinocchio::SE3> placements;
  std::vector<Vec6> subspaces;
};
NeutralKinematics neutral_kinematics(const pinocchio::Model& model);

}  // namespace lkm
