// Lean data (see lkm/lean_data.hpp).

#include "lkm/lean_data.hpp"

#include <algorithm>
#include <stdexcept>

#include <pinocchio/algorithm/check-data.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>

namespace lkm {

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

NeutralKinematics neutral_kinematics(const pinocchio::Model& model) {
  pinocchio::Data data = lean_data(model);
  pinocchio::forwardKinematics(model, data, pinocchio::neutral(model));
  NeutralKinematics out;
  out.placements.assign(data.oMi.begin(), data.oMi.end());
  out.subspaces.assign(std::size_t(model.njoints), Vec6::Zero());
  for (int j = 1; j < model.njoints; ++j)
    if (model.joints[std::size_t(j)].nv() > 0)
      out.subspaces[std::size_t(j)] = data.joints[std::size_t(j)].S().matrix().col(0);
  return out;
}

}  // namespace lkm
