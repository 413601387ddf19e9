// Capsule distances (see lkm/capsules.hpp).

#include "lkm/capsules.hpp"

#include <algorithm>
#include <limits>
#include <stdexcept>

#include <coal/shape/geometric_shapes_utility.h>

#include <pinocchio/algorithm/geometry.hpp>
#include <pinocchio/algorithm/joint-configuration.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/collision/coal-pinocchio-conversions.hpp>

#include "lkm/lean_data.hpp"

namespace lkm {

Capsules::Capsules(const pinocchio::GeometryModel& geometry, const std::vector<int>& links,
                 double length_scale, double tie_tolerance)
    : n_(int(links.size())),
      link_(links),
      geometry_of_(links.size(), -1),
      shape_(links.size(), nullptr),
      placement_(links.size()),
      box_(links.size()),
      order_(links.size()),
      request_(true),
      solver_(request_),
      tie_(tie_tolerance * length_scale),
      margin_(kCullingMargin * length_scale) {
  if (int(geometry.ngeoms) != n_)
    throw std::invalid_argument("one capsule per link is needed (capsule_links names their links)");
  for (int g = 0; g < n_; ++g) {
    const int k = link_[g];
    if (k < 0 || k >= n_ || geometry_of_[k] >= 0)
      throw std::invalid_argument("capsule_links must give each link exactly one capsule");
    geometry_of_[k] = g;
    shape_[g] = dynamic_cast<const coal::Capsule*>(geometry.geometryObjects[g].geometry.get());
    if (shape_[g] == nullptr)
      throw std::invalid_argument("every geometry object must be a coal.Capsule");
    order_[g] = g;
  }
  sorted_link_.resize(links.size());
  for (int k = 0; k < 3; ++k) low_[k].resize(links.size()), high_[k].resize(links.size());
  static const coal::DistanceFunctionMatrix table;
  capsule_distance_ = table.distance_matrix[coal::GEOM_CAPSULE][coal::GEOM_CAPSULE];
  if (capsule_distance_ == nullptr)
    throw std::invalid_argument("coal has no capsule-capsule distance");
  int shortest = 0;
  for (int k = 1; k < n_; ++k)
    if (shape_[geometry_of_[k]]->halfLength < shape_[geometry_of_[shortest]]->halfLength)
      shortest = k;
  across_ = ordered((shortest + n_ - 1) % n_, (shortest + 1) % n_);
}

void Capsules::place(const pinocchio::GeometryData& data) {
  for (int g = 0; g < n_; ++g) {
    placement_[g] = pinocchio::toCoalTransform3s(data.oMg[g]);
    coal::computeBV<coal::AABB, coal::Capsule>(*shape_[g], placement_[g], box_[g]);
  }
}

Clearance Capsules::closest() {
  found_.clear();
  double best = std::numeric_limits<double>::infinity();
  auto compute = [&](const std::pair<int, int>& p) {
    const double d = distance(p.first, p.second);
    found_.push_back({p, d});
    best = std::min(best, d);
  };
  if (previous_.first >= 0) compute(previous_);
  if (across_ != previous_) compute(across_);
  double bound = best + tie_ + margin_;
  sort_boxes();
  // The boxes in sweep order, one array per axis and side: s the sweep axis.
  const int s = int(axis_), u = (s + 1) % 3, v = (s + 2) % 3;
  const double *ls = low_[s].data(), *hs = high_[s].data(), *lu = low_[u].data(),
               *hu = high_[u].data(), *lv = low_[v].data(), *hv = high_[v].data();
  for (int a = 0; a < n_; ++a) {
    for (int b = a + 1; b < n_; ++b) {
      // The box distance, axis by axis (sorted: low_s[a] <= low_s[b], so the
      // gap along s is low_s[b] - high_s[a] when positive).
      const double reach = std::max(bound, 0.0);  // boxes at 0 may hold overlapping capsules
      const double gs = ls[b] - hs[a];
      if (gs > reach) break;
      const double gu = std::max(lu[b] - hu[a], lu[a] - hu[b]);
      if (gu > reach) continue;
      const double gv = std::max(lv[b] - hv[a], lv[a] - hv[b]);
      if (gv > reach) continue;
      const double ps = std::max(gs, 0.0), pu = std::max(gu, 0.0), pv = std::max(gv, 0.0);
      if (ps * ps + pu * pu + pv * pv > reach * reach) continue;
      if (adjacent(sorted_link_[a], sorted_link_[b])) continue;
      const std::pair<int, int> p = ordered(sorted_link_[a], sorted_link_[b]);
      if (p == previous_ || p == across_) continue;  // computed first
      const double d = distance(p.first, p.second);
      found_.push_back({p, d});
      if (d < best) best = d, bound = best + tie_ + margin_;
    }
  }
  Clearance c;
  c.distance = best;
  const double tie = best + tie_;
  for (const auto& f : found_) {
    if (f.second <= tie && (c.pair < 0 || pair_index(f.first) < c.pair)) {
      c.pair = pair_index(f.first);
      c.link1 = f.first.first, c.link2 = f.first.second;
    }
  }
  previous_ = {c.link1, c.link2};
  return c;
}

VecX Capsules::all() {
  VecX out(pairs());
  int k = 0;
  for (int i = 0; i < n_; ++i)
    for (int j = i + 2; j < (i == 0 ? n_ - 1 : n_); ++j) out[k++] = distance(i, j);
  return out;
}

// coal's distance of the capsules of links i and j (lower geometry index first,
// as a collision pair of Pinocchio's would have them).
double Capsules::distance(int i, int j) {
  int g = geometry_of_[i], h = geometry_of_[j];
  if (g > h) std::swap(g, h);
  result_.clear();
  return capsule_distance_(shape_[g], placement_[g], shape_[h], placement_[h], &solver_, request_,
                           result_);
}

// The boxes sorted by their lower ends along the axis of largest spread
// (insertion sort from the previous order: little changes between calls).
void Capsules::sort_boxes() {
  Eigen::Vector3d low = box_[0].min_, high = box_[0].max_;
  for (int g = 1; g < n_; ++g) low = low.cwiseMin(box_[g].min_), high = high.cwiseMax(box_[g].max_);
  (high - low).maxCoeff(&axis_);
  for (int a = 1; a < n_; ++a) {
    const int g = order_[a];
    const double key = box_[g].min_[axis_];
    int b = a;
    for (; b > 0 && box_[order_[b - 1]].min_[axis_] > key; --b) order_[b] = order_[b - 1];
    order_[b] = g;
  }
  for (int a = 0; a < n_; ++a) {
    const coal::AABB& box = box_[order_[a]];
    for (int k = 0; k < 3; ++k) low_[k][a] = box.min_[k], high_[k][a] = box.max_[k];
    sorted_link_[a] = link_[order_[a]];
  }
}

Clearance neutral_clearance(const pinocchio::Model& model, const pinocchio::GeometryModel& geometry,
                            const std::vector<int>& links, double length_scale,
                            double tie_tolerance) {
  pinocchio::GeometryModel capsules(geometry);
  capsules.removeAllCollisionPairs();
  pinocchio::GeometryData geometry_data(capsules);
  pinocchio::Data data = lean_data(model);
  pinocchio::forwardKinematics(model, data, pinocchio::neutral(model));
  pinocchio::updateGeometryPlacements(model, data, capsules, geometry_data);
  Capsules c(capsules, links, length_scale, tie_tolerance);
  c.place(geometry_data);
  return c.closest();
}

}  // namespace lkm
