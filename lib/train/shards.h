#pragma once

// The fixed reduction order of a training step's gradient (docs/training.md, "Shards"), so that
// the bits of the sum do not depend on how many ranks computed it.
//
// The global batch of a step is S shards of `shard` windows: shard i is windows
// [i * shard, (i + 1) * shard) of the step's draw, one forward and backward of its own. Their
// gradients (and losses) are added as one binary tree over the shards 0..S-1 that depends on S
// alone: sum(lo, hi) = sum(lo, mid) + sum(mid, hi), mid = lo + the largest power of two below
// hi - lo. With N ranks, rank r holds the block of shards [r * S/N, (r + 1) * S/N): it sums the
// largest tree nodes inside its block (ShardTreeNodesIn) on its device, and rank 0 adds those
// nodes of every rank up the rest of the tree (SumShardTree). One process (N = 1) evaluates
// the whole tree on its device. Float addition is commutative bit for bit, and every addition
// of the tree has the same two operands whatever N is, so the sum has the same bits.
//
// Header-only and free of OpenCL and MPI (tests/unit_shards_test.cpp).

#include <algorithm>
#include <cstddef>
#include <vector>

namespace silk {

struct ShardRange {
  int lo = 0, hi = 0;  // shards lo..hi-1
  bool operator==(const ShardRange& other) const { return lo == other.lo && hi == other.hi; }
};

// Where the tree splits [lo, hi) (hi - lo >= 2): lo + the largest power of two below hi - lo.
inline int ShardTreeSplit(int lo, int hi) {
  int half = 1;
  while (2 * half < hi - lo) half *= 2;
  return lo + half;
}

// The largest nodes of the tree over [0, total) that lie inside [lo, hi), left to right.
inline void AppendShardTreeNodes(ShardRange node, int lo, int hi, std::vector<ShardRange>* out) {
  if (node.hi <= lo || node.lo >= hi) return;
  if (lo <= node.lo && node.hi <= hi) {
    out->push_back(node);
    return;
  }
  const int mid = ShardTreeSplit(node.lo, node.hi);
  AppendShardTreeNodes({node.lo, mid}, lo, hi, out);
  AppendShardTreeNodes({mid, node.hi}, lo, hi, out);
}
inline std::vector<ShardRange> ShardTreeNodesIn(int total, int lo, int hi) {
  std::vector<ShardRange> nodes;
  AppendShardTreeNodes({0, total}, lo, hi, &nodes);
  return nodes;
}

// The shard size of a rank's batch: the largest divisor of `batch` that is at most `max_shard`
// (--shard). Two runs are the same run bit for bit when this is the same for both, e.g.
// 1 x 64 and 2 x 32 with the default 32. When that divisor is under half of `max_shard`
// (a prime batch above it, 37, or 70 = 5 x 14), the batch is one shard rather than many small
// ones.
inline int ShardWindows(int batch, int max_shard) {
  int s = std::min(batch, max_shard);
  while (batch % s != 0) --s;
  return 2 * s < max_shard && s < batch ? batch : s;
}

// Deepest nesting of ShardTreeSplit under a node of `shards` shards (the partial sums a device
// evaluation keeps at once): 0 for one shard, ceil(log2(shards)) in general.
inline int ShardTreeDepth(int shards) {
  int depth = 0;
  while ((1 << depth) < shards) ++depth;
  return depth;
}

// Rank 0's part of the tree: `nodes` are the ShardTreeNodesIn of every block (blocks of
// total / blocks shards, rank order), each `width` floats; writes the sum over [0, total) in
// the tree's order to out[0..width).
inline void SumShardTreeNode(ShardRange node, int block, const std::vector<const float*>& nodes,
                             size_t* next, size_t width, float* out) {
  if (node.lo / block == (node.hi - 1) / block) {  // inside one block: a node some rank summed
    const float* value = nodes.at((*next)++);
    std::copy(value, value + width, out);
    return;
  }
  const int mid = ShardTreeSplit(node.lo, node.hi);
  SumShardTreeNode({node.lo, mid}, block, nodes, next, width, out);
  std::vector<float> right(width);
  SumShardTreeNode({mid, node.hi}, block, nodes, next, width, right.data());
  for (size_t i = 0; i < width; ++i) out[i] = out[i] + right[i];
}
inline void SumShardTree(int total, int blocks, const std::vector<const float*>& nodes,
                         size_t width, float* out) {
  size_t next = 0;
  SumShardTreeNode({0, total}, total / blocks, nodes, &next, width, out);
}

}  // namespace silk
