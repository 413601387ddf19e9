// lkm-engine-check: the engine's algorithms with no Python in the process.
//
// Reads a loop's URDF with Pinocchio's parser, welds the cut link's ghost
// (the one link named "*_ghost") to the real link where the two coincide at
// home, takes the stick cylinders as capsules, and prints one closure solve
// from home and every assembly mode at the given active angles:
//
//   lkm-engine-check URDF [--active A,B,C,J,K,L] [--at 0.1,-0.2,...]
//
// Joints are the URDF's joint_<label>, in the order of their labels (loop
// order for the package's URDFs). Output, one record a line, numbers with 17
// significant digits:
//
//   joints n
//   solve <status> <iterations> <|e|>
//   q <n angles>
//   modes <count> <complete> <complex solutions>
//   mode <n angles>           (count lines)
//
// Exit status 0 when the solve converged and the modes are complete.

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <pinocchio/algorithm/frames.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/parsers/urdf.hpp>

#include "lkm/engine.hpp"

namespace {

std::vector<std::string> split(const std::string& text) {
  std::vector<std::string> out;
  std::stringstream stream(text);
  std::string item;
  while (std::getline(stream, item, ',')) out.push_back(item);
  return out;
}

void print_row(const char* tag, const Eigen::VectorXd& q) {
  std::printf("%s", tag);
  for (Eigen::Index i = 0; i < q.size(); ++i) std::printf(" %.17g", q[i]);
  std::printf("\n");
}

int fail(const std::string& message) {
  std::fprintf(stderr, "lkm-engine-check: %s\n", message.c_str());
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) return fail("usage: lkm-engine-check URDF [--active A,B,...] [--at a1,a2,...]");
  const std::string path = argv[1];
  std::vector<std::string> active_labels = {"A", "B", "C", "J", "K", "L"};
  std::vector<double> at = {0.1, -0.2, 0.15, 0.05, -0.1, 0.2};
  for (int k = 2; k + 1 < argc; k += 2) {
    const std::string flag = argv[k];
    if (flag == "--active") {
      active_labels = split(argv[k + 1]);
    } else if (flag == "--at") {
      at.clear();
      for (const std::string& x : split(argv[k + 1])) at.push_back(std::strtod(x.c_str(), nullptr));
    } else {
      return fail("unknown option " + flag);
    }
  }
  try {
    pinocchio::Model model;
    pinocchio::urdf::buildModel(path, model);
    pinocchio::GeometryModel collision;
    pinocchio::urdf::buildGeom(model, path, pinocchio::COLLISION, collision);

    // Loop order: the joints joint_<label> by label.
    std::vector<std::pair<std::string, int>> joints;
    for (int j = 1; j < model.njoints; ++j) {
      const std::string& name = model.names[std::size_t(j)];
      if (name.rfind("joint_", 0) == 0) joints.emplace_back(name.substr(6), j);
    }
    std::sort(joints.begin(), joints.end());
    std::vector<int> joint_ids;
    for (const auto& j : joints) joint_ids.push_back(j.second);
    const int n = int(joint_ids.size());

    pinocchio::Data data(model);
    pinocchio::framesForwardKinematics(model, data, pinocchio::neutral(model));
    double longest = 0.0;
    for (int i = 0; i < n; ++i) {
      const auto& a = data.oMi[std::size_t(joint_ids[std::size_t(i)])].translation();
      const auto& b = data.oMi[std::size_t(joint_ids[std::size_t((i + 1) % n)])].translation();
      longest = std::max(longest, (b - a).norm());
    }

    // The weld: the ghost's frame and the real link's frame placed where the ghost is at home.
    pinocchio::FrameIndex ghost = model.nframes, real = model.nframes;
    for (pinocchio::FrameIndex f = 0; f < pinocchio::FrameIndex(model.nframes); ++f) {
      const std::string& name = model.frames[f].name;
      if (model.frames[f].type == pinocchio::BODY && name.size() > 6 &&
          name.compare(name.size() - 6, 6, "_ghost") == 0) {
        if (ghost != pinocchio::FrameIndex(model.nframes)) return fail("more than one ghost link");
        ghost = f;
        real = model.getFrameId(name.substr(0, name.size() - 6), pinocchio::BODY);
      }
    }
    if (ghost == pinocchio::FrameIndex(model.nframes) || real >= pinocchio::FrameIndex(model.nframes))
      return fail("no ghost link and its real link in the URDF");
    const pinocchio::Frame& g = model.frames[ghost];
    const pinocchio::Frame& r = model.frames[real];
    const pinocchio::SE3 offset = data.oMf[real].actInv(data.oMf[ghost]);
    pinocchio::FrameAnchorConstraintModel weld(model, g.parentJoint, g.placement, r.parentJoint,
                                               r.placement * offset);

    // Capsules: the stick cylinders of links link_<k>.
    pinocchio::GeometryModel capsules;
    std::vector<int> capsule_links;
    for (const pinocchio::GeometryObject& object : collision.geometryObjects) {
      const auto* cylinder = dynamic_cast<const coal::Cylinder*>(object.geometry.get());
      if (cylinder == nullptr) continue;
      const std::string& frame = model.frames[object.parentFrame].name;
      capsule_links.push_back(std::atoi(frame.substr(frame.find('_') + 1).c_str()));
      pinocchio::GeometryObject capsule(object);
      capsule.geometry = std::make_shared<coal::Capsule>(cylinder->radius, 2.0 * cylinder->halfLength);
      capsules.addGeometryObject(capsule);
    }

    std::vector<int> active;
    for (const std::string& label : active_labels) {
      const auto it = std::find_if(joints.begin(), joints.end(),
                                   [&](const auto& j) { return j.first == label; });
      if (it == joints.end()) return fail("no joint " + label);
      active.push_back(int(it - joints.begin()));
    }
    std::sort(active.begin(), active.end());
    if (int(at.size()) != int(active.size())) return fail("one --at angle per active joint is needed");

    Eigen::MatrixXd limits(n, 2);
    limits.col(0).setConstant(-std::numeric_limits<double>::infinity());
    limits.col(1).setConstant(std::numeric_limits<double>::infinity());
    const pinocchio::FrameIndex end_effector = model.getFrameId("link_6", pinocchio::BODY);

    lkm::Engine engine(model, weld, capsules, joint_ids, capsule_links, int(end_effector), longest,
                       limits, active, lkm::Settings());
    const Eigen::VectorXd actives = Eigen::Map<const Eigen::VectorXd>(at.data(), Eigen::Index(at.size()));
    const lkm::SolveResult solve = engine.solve(actives, nullptr, engine.settings().max_iterations);
    std::printf("joints %d\n", n);
    std::printf("solve %d %d %.17g\n", int(solve.status), solve.iterations, solve.error_norm);
    print_row("q", solve.angles);
    const lkm::ModeResult modes = engine.assembly_modes(actives);
    std::printf("modes %d %d %d\n", int(modes.configurations.rows()), int(modes.complete),
                modes.complex_count);
    for (Eigen::Index m = 0; m < modes.configurations.rows(); ++m)
      print_row("mode", modes.configurations.row(m).transpose());
    return solve.converged() && modes.complete ? 0 : 1;
  } catch (const std::exception& error) {
    return fail(error.what());
  }
}
