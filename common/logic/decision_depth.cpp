#include "common/logic/decision_depth.hpp"

#include <algorithm>
#include <cstdint>
#include <vector>

namespace mlsr {

namespace {

enum class Mark : std::uint8_t { unvisited, on_path, done };

// Depth-first longest path over the active states; an edge back to a state on the current path
// is a cycle. Iterative (no recursion depth bound on the number of states).
struct DepthSearch {
  const Dfa& dfa;
  std::vector<Mark> mark;
  std::vector<int> depth;  // states on the longest active path from q (q included)

  bool visit(int root) {
    struct Frame { int q; int letter; };
    std::vector<Frame> stack{{root, 0}};
    mark[root] = Mark::on_path;
    depth[root] = 1;
    while (!stack.empty()) {
      Frame& f = stack.back();
      if (f.letter == dfa.num_letters()) {
        mark[f.q] = Mark::done;
        const int finished = depth[f.q];
        stack.pop_back();
        if (!stack.empty()) depth[stack.back().q] = std::max(depth[stack.back().q], 1 + finished);
        continue;
      }
      const int to = dfa.next(f.q, static_cast<std::uint32_t>(f.letter++));
      if (!dfa.is_active(to)) continue;
      if (mark[to] == Mark::on_path) return false;
      if (mark[to] == Mark::done) {
        depth[f.q] = std::max(depth[f.q], 1 + depth[to]);
        continue;
      }
      mark[to] = Mark::on_path;
      depth[to] = 1;
      stack.push_back({to, 0});
    }
    return true;
  }
};

}  // namespace

std::optional<int> decision_depth(const Dfa& dfa) {
  DepthSearch search{dfa, std::vector<Mark>(static_cast<size_t>(dfa.num_states), Mark::unvisited),
                     std::vector<int>(static_cast<size_t>(dfa.num_states), 0)};
  int longest = 0;
  for (int q = 0; q < dfa.num_states; ++q) {
    if (!dfa.is_active(q) || search.mark[q] != Mark::unvisited) continue;
    if (!search.visit(q)) return std::nullopt;
    longest = std::max(longest, search.depth[q]);
  }
  return longest;
}

}  // namespace mlsr
