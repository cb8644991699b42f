#include "io/proximity.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <functional>
#include <limits>

namespace skein::io {
namespace {

/// A grid cell: its coordinates (⌊(x − lo) / c⌋ per axis, 0 for a missing axis), kept as
/// doubles so that no coordinate range can overflow an integer.
using Cell = std::array<double, 3>;

double distance(const Points& p, Eigen::Index a, Eigen::Index b) {
  double sum = 0.0;
  for (Eigen::Index k = 0; k < p.rows(); ++k) sum += (p(k, a) - p(k, b)) * (p(k, a) - p(k, b));
  return std::sqrt(sum);
}

}  // namespace

std::optional<std::pair<Eigen::Index, Eigen::Index>> first_close_pair(const Points& points, double radius,
                                                                       double floor) {
  const Eigen::Index n = points.cols(), dim = points.rows();
  if (n < 2) return std::nullopt;
  const double cell = std::max(radius, floor);
  const Vec lo = points.rowwise().minCoeff();
  // The occupied cells, sorted; each lists its columns in ascending order.
  std::vector<std::pair<Cell, Eigen::Index>> sorted(static_cast<std::size_t>(n));
  for (Eigen::Index i = 0; i < n; ++i) {
    Cell c{0.0, 0.0, 0.0};
    for (Eigen::Index k = 0; k < dim; ++k) c[static_cast<std::size_t>(k)] = std::floor((points(k, i) - lo[k]) / cell) + 0.0;
    sorted[static_cast<std::size_t>(i)] = {c, i};
  }
  std::sort(sorted.begin(), sorted.end());
  std::vector<Cell> cells;                    // unique, ascending
  std::vector<std::size_t> first;             // cells[c]'s columns: members[first[c] .. first[c + 1])
  std::vector<Eigen::Index> members(sorted.size());
  for (std::size_t k = 0; k < sorted.size(); ++k) {
    if (cells.empty() || cells.back() != sorted[k].first) {
      cells.push_back(sorted[k].first);
      first.push_back(k);
    }
    members[k] = sorted[k].second;
  }
  first.push_back(sorted.size());
  sorted = {};
  // A cell with more than `full` columns holds a close pair among its first full + 1; so
  // does every column past `last` lie beyond the first violation, and every cell holds at
  // most full + 1 columns up to `last`.
  const std::size_t full = dim == 3 ? 8 : 4;
  Eigen::Index last = n - 1;
  if (cell == radius)
    for (std::size_t ci = 0; ci < cells.size(); ++ci)
      if (first[ci + 1] - first[ci] > full) last = std::min(last, members[first[ci] + full]);
  // Every close pair among the columns up to `last`, cell by cell: the cells c + (dx, dy,
  // −1 .. +1) are consecutive in `cells`, and their start only moves forward as c does.
  const int reach_z = dim == 3 ? 1 : 0;
  std::pair<Eigen::Index, Eigen::Index> best{n, n};  // (later, earlier)
  std::array<std::size_t, 9> cursor{};
  for (std::size_t ci = 0; ci < cells.size(); ++ci) {
    const Cell& c = cells[ci];
    for (int dx = -1, o = 0; dx <= 1; ++dx)
      for (int dy = -1; dy <= 1; ++dy, ++o) {
        const Cell from{c[0] + dx, c[1] + dy, c[2] - reach_z};
        std::size_t& at = cursor[static_cast<std::size_t>(o)];
        while (at < cells.size() && cells[at] < from) ++at;
        for (std::size_t cj = at;
             cj < cells.size() && cells[cj][0] == from[0] && cells[cj][1] == from[1] && cells[cj][2] <= c[2] + reach_z;
             ++cj)
          for (std::size_t a = first[ci]; a < first[ci + 1] && members[a] <= last; ++a)
            for (std::size_t b = first[cj]; b < first[cj + 1] && members[b] < members[a]; ++b)
              if (distance(points, members[a], members[b]) < radius) best = std::min(best, {members[a], members[b]});
      }
  }
  if (best.first == n) return std::nullopt;
  return best;
}

namespace {

/// A node of the bounding-volume hierarchy: the bounds of its grown boxes; a leaf lists
/// boxes [first, first + count) of the hierarchy's order, an inner node has two children.
struct Node {
  std::array<double, 3> lo{}, hi{};
  std::size_t first = 0, count = 0;
  std::size_t left = 0, right = 0;
};

constexpr std::size_t kLeafSize = 4;

class BoxHierarchy {
 public:
  BoxHierarchy(const std::vector<Box>& boxes, double margin) : boxes_(boxes), margin_(margin) {
    for (std::size_t k = 0; k < boxes.size(); ++k) order_.push_back(k);
    // Identical boxes (an aliased list repeats one box): keep the lowest index only.
    auto corners = [&](std::size_t k) {
      std::array<double, 6> c{};
      for (Eigen::Index a = 0; a < boxes[k].min.size(); ++a) {
        c[static_cast<std::size_t>(a)] = boxes[k].min[a];
        c[static_cast<std::size_t>(a) + 3] = boxes[k].max[a];
      }
      return c;
    };
    std::sort(order_.begin(), order_.end(), [&](std::size_t a, std::size_t b) {
      const auto ca = corners(a), cb = corners(b);
      return ca != cb ? ca < cb : a < b;
    });
    order_.erase(std::unique(order_.begin(), order_.end(),
                             [&](std::size_t a, std::size_t b) { return corners(a) == corners(b); }),
                 order_.end());
    if (!order_.empty()) build(0, order_.size());
  }

  /// The smallest box index o with rule(p, boxes[o]), or boxes.size().
  std::size_t first_hit(const Vec& p, const BoxRule& rule) const {
    std::size_t best = boxes_.size();
    if (nodes_.empty()) return best;
    std::vector<std::size_t>& stack = stack_;
    stack.assign(1, 0);
    while (!stack.empty()) {
      const Node& node = nodes_[stack.back()];
      stack.pop_back();
      if (!contains(node.lo, node.hi, p)) continue;
      if (node.count == 0) {
        stack.push_back(node.left);
        stack.push_back(node.right);
        continue;
      }
      for (std::size_t k = node.first; k < node.first + node.count; ++k) {
        const std::size_t o = order_[k];
        if (o < best && grown_contains(boxes_[o], p) && rule(p, boxes_[o])) best = o;
      }
    }
    return best;
  }

 private:
  bool contains(const std::array<double, 3>& lo, const std::array<double, 3>& hi, const Vec& p) const {
    for (Eigen::Index a = 0; a < p.size(); ++a) {
      const auto k = static_cast<std::size_t>(a);
      if (p[a] < lo[k] || p[a] > hi[k]) return false;
    }
    return true;
  }
  bool grown_contains(const Box& b, const Vec& p) const {
    for (Eigen::Index a = 0; a < p.size(); ++a)
      if (p[a] < b.min[a] - margin_ || p[a] > b.max[a] + margin_) return false;
    return true;
  }

  /// Builds the node of order_[begin, end) (median split on the longest axis); its index.
  std::size_t build(std::size_t begin, std::size_t end) {
    const std::size_t index = nodes_.size();
    nodes_.emplace_back();
    const auto dim = static_cast<std::size_t>(boxes_[order_[begin]].min.size());
    Node node;
    node.lo.fill(std::numeric_limits<double>::infinity());
    node.hi.fill(-std::numeric_limits<double>::infinity());
    for (std::size_t k = begin; k < end; ++k) {
      const Box& b = boxes_[order_[k]];
      for (std::size_t a = 0; a < dim; ++a) {
        node.lo[a] = std::min(node.lo[a], b.min[static_cast<Eigen::Index>(a)] - margin_);
        node.hi[a] = std::max(node.hi[a], b.max[static_cast<Eigen::Index>(a)] + margin_);
      }
    }
    if (end - begin <= kLeafSize) {
      node.first = begin;
      node.count = end - begin;
    } else {
      std::size_t axis = 0;
      for (std::size_t a = 1; a < dim; ++a)
        if (node.hi[a] - node.lo[a] > node.hi[axis] - node.lo[axis]) axis = a;
      const auto ax = static_cast<Eigen::Index>(axis);
      const std::size_t mid = begin + (end - begin) / 2;
      std::nth_element(order_.begin() + static_cast<std::ptrdiff_t>(begin), order_.begin() + static_cast<std::ptrdiff_t>(mid),
                       order_.begin() + static_cast<std::ptrdiff_t>(end), [&](std::size_t a, std::size_t b) {
                         return boxes_[a].min[ax] + boxes_[a].max[ax] < boxes_[b].min[ax] + boxes_[b].max[ax];
                       });
      node.left = build(begin, mid);
      node.right = build(mid, end);
    }
    nodes_[index] = node;
    return index;
  }

  const std::vector<Box>& boxes_;
  double margin_;
  std::vector<std::size_t> order_;
  std::vector<Node> nodes_;
  mutable std::vector<std::size_t> stack_;
};

}  // namespace

std::optional<std::pair<Eigen::Index, std::size_t>> first_box_hit(const Points& points, const std::vector<Box>& boxes,
                                                                  double margin, const BoxRule& rule) {
  if (boxes.empty()) return std::nullopt;
  const BoxHierarchy hierarchy(boxes, margin);
  Vec p(points.rows());
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    p = points.col(i);
    const std::size_t o = hierarchy.first_hit(p, rule);
    if (o < boxes.size()) return std::pair{i, o};
  }
  return std::nullopt;
}

}  // namespace skein::io
