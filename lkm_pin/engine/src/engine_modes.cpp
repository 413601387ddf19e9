// The engine's assembly modes (see lkm/engine.hpp and lkm/modes.hpp): the
// elimination's candidates polished by Newton.

#include <algorithm>
#include <cmath>
#include <string>

#include "lkm/capsules.hpp"
#include "lkm/engine.hpp"
#include "lkm/modes.hpp"

namespace lkm {

ModeResult Engine::assembly_modes(const VecX& actives) {
  const VecX a = check_active(actives);
  VecX q = VecX::Zero(n());
  for (std::size_t k = 0; k < active_.size(); ++k) q[active_[k]] = a[k];
  Lock lock(*this);
  ModeResult best;
  std::vector<std::string> problems;
  for (int attempt = 0; attempt < eliminator_->attempts(); ++attempt) {
    ModeResult r = polish(eliminator_->run(q, attempt));
    if (r.complete || attempt == 0) best = r;
    best.attempts = attempt + 1;
    if (r.complete) return best;
    if (std::find(problems.begin(), problems.end(), r.problem) == problems.end())
      problems.push_back(r.problem);
  }
  best.problem.clear();
  for (const std::string& p : problems) best.problem += (best.problem.empty() ? "" : "; ") + p;
  return best;
}

ModeResult Engine::polish(const modes::Elimination& e) {
  ModeResult r;
  r.complex_count = e.complex_count;
  r.real_eigenvalues = e.real_count;
  r.first = e.first;
  r.reversed = e.reversed;
  r.merged = e.merged;
  r.problem = e.problem;
  std::vector<VecX> found;
  std::vector<SolveResult> results;
  std::vector<int> its;
  if (e.problem.empty()) {
    for (const VecX& candidate : e.candidates) {
      VecX angles = candidate;
      bool stagnated = false;
      const int it = newton(angles, s_.max_iterations, false, stagnated);
      if (!converged()) {
        r.problem = "a real eigenvalue did not polish to a closed configuration";
        break;
      }
      double moved = 0.0;
      for (int i = 0; i < n(); ++i) moved = std::max(moved, std::abs(wrap(angles[i] - candidate[i])));
      if (moved > kModePolishDistance) {
        r.problem = "a real eigenvalue polished to a configuration " + std::to_string(moved) +
                    " rad away";
        break;
      }
      for (int k = 0; k < 6; ++k) angles[passive_[k]] = wrap_below(angles[passive_[k]]);
      bool same = false;
      for (const VecX& other : found) {
        double gap = 0.0;
        for (int i = 0; i < n(); ++i) gap = std::max(gap, std::abs(wrap(angles[i] - other[i])));
        same = same || gap <= kModeDistinction;
      }
      if (same) {
        ++r.merged;
        continue;
      }
      SolveResult s;
      VecX kept = angles;
      evaluate(kept);
      finish(s, kept, it, stagnated);
      found.push_back(s.angles);
      results.push_back(s);
      its.push_back(it);
    }
  }
  r.complete = r.problem.empty();
  const int k = int(found.size());
  r.configurations.resize(k, n());
  r.error_norm.resize(k);
  r.sigma.resize(k);
  r.clearance.resize(k);
  r.link1.resize(k);
  r.link2.resize(k);
  r.iterations.resize(k);
  for (int m = 0; m < k; ++m) {
    r.configurations.row(m) = found[m].transpose();
    r.error_norm[m] = results[m].error_norm;
    r.sigma[m] = sigma_ratio(results[m].passive_matrix);
    const Clearance c = measure(found[m]);
    r.clearance[m] = c.distance;
    r.link1[m] = c.link1;
    r.link2[m] = c.link2;
    r.iterations[m] = its[m];
  }
  return r;
}

}  // namespace lkm
