// The links' capsules and the smallest distance between non-adjacent ones.

#pragma once

#include <utility>
#include <vector>

#include <coal/BV/AABB.h>
#include <coal/collision_data.h>
#include <coal/distance_func_matrix.h>
#include <coal/narrowphase/narrowphase.h>
#include <coal/shape/geometric_shapes.h>
#include <coal/math/transform.h>

#include <pinocchio/geometry.hpp>
#include <pinocchio/multibody.hpp>

#include "lkm/fwd.hpp"
#include "lkm/results.hpp"

namespace lkm {

// Capsule distances between the bounds of rounding: the box of a capsule and
// coal's distance of two capsules are both computed from the placements, each
// within a few units in the last place of the coordinates; culling keeps
// every pair whose box distance is within this margin (times L) of the bound,
// far more than that rounding and far less than any distance that matters.
constexpr double kCullingMargin = 1e-9;

// The links' capsules and the distances between non-adjacent ones.
//
// Pair order: the non-adjacent link pairs (i, j), i < j, ascending; the k-th
// of them is pair k (Clearance::pair, loop.pair_links in Python). Nothing is
// kept per pair: the geometry model holds the capsules alone, and a pair's
// distance is computed when needed by coal's function for two capsules (from
// coal's distance table, as coal::distance and Pinocchio's ComputeDistance
// call it) on one solver, with the request Pinocchio's GeometryData makes.
//
// The smallest distance is culled with axis-aligned boxes (coal::computeBV
// of each capsule at its placement): two capsules are at least as far apart
// as their boxes, and only capsules whose boxes overlap can overlap. A sweep
// along the axis of largest spread visits the boxes sorted by their lower
// ends and stops as soon as the gap along that axis exceeds the bound; a
// pair's distance is computed only if its box distance is within the bound.
// The bound is the smallest distance found so far plus the tie tolerance and
// the culling margin, starting from two pairs computed first: the closest
// pair of the previous call and the pair across the shortest link. Every pair
// within the tie tolerance of the smallest distance is therefore computed,
// and the result is the one all n (n - 3) / 2 distances give: the smallest
// distance, and the first pair in pair order within the tie tolerance of it.
class Capsules {
 public:
  // geometry: one coal::Capsule per link (geometry object g belongs to link
  // links[g]); distances within tie_tolerance * length_scale of the smallest
  // are a tie. Throws std::invalid_argument otherwise.
  Capsules(const pinocchio::GeometryModel& geometry, const std::vector<int>& links,
           double length_scale, double tie_tolerance);

  int pairs() const { return n_ * (n_ - 3) / 2; }

  // Placements of the capsules (oMg of geometry data updated for a configuration).
  void place(const pinocchio::GeometryData& data);

  // The smallest distance and the first pair in pair order within the tie
  // tolerance of it, at the placements.
  Clearance closest();

  // Every pair's distance, in pair order.
  VecX all();

 private:
  static std::pair<int, int> ordered(int i, int j) { return {std::min(i, j), std::max(i, j)}; }
  bool adjacent(int i, int j) const {
    const int d = std::abs(i - j);
    return d <= 1 || d == n_ - 1;
  }
  // Index of the non-adjacent pair (i, j), i < j, in pair order: row 0 holds
  // j = 2 .. n - 2, row i >= 1 holds j = i + 2 .. n - 1.
  int pair_index(const std::pair<int, int>& p) const {
    const int i = p.first, j = p.second;
    if (i == 0) return j - 2;
    return (n_ - 3) + (i - 1) * (n_ - 2) - (i - 1) * i / 2 + (j - i - 2);
  }
  double distance(int i, int j);
  void sort_boxes();

  int n_;
  std::vector<int> link_, geometry_of_;  // link of each geometry object, and back
  std::vector<const coal::Capsule*> shape_;
  std::vector<coal::Transform3s> placement_;
  std::vector<coal::AABB> box_;
  std::vector<int> order_, sorted_link_;  // geometry objects and their links in sweep order
  std::vector<double> low_[3], high_[3];  // their boxes, by axis
  Eigen::Index axis_ = 0;
  coal::DistanceRequest request_;
  coal::GJKSolver solver_;
  coal::DistanceResult result_;
  coal::DistanceFunctionMatrix::DistanceFunc capsule_distance_ = nullptr;
  double tie_, margin_;
  std::pair<int, int> across_{-1, -1}, previous_{-1, -1};
  std::vector<std::pair<std::pair<int, int>, double>> found_;
};

// The smallest clearance between non-adjacent capsules at the model's neutral
// configuration (home), on data of its own: the check a loop model makes when
// it is built. Same arguments as Capsules.
Clearance neutral_clearance(const pinocchio::Model& model, const pinocchio::GeometryModel& geometry,
                            const std::vector<int>& links, double length_scale,
                            double tie_tolerance);

}  // namespace lkm
