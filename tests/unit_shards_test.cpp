// The shard tree (lib/train/shards.h): the gradient sum of a step has the same bits whatever the
// number of ranks that computed it, because every rank count evaluates the same tree of float
// additions. Simulated on the host with random vectors; tests/cli_mpi_test.cpp checks it with
// mpirun and the real trainer.

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "lib/train/shards.h"

namespace silk {
namespace {

using Vectors = std::vector<std::vector<float>>;

// What a rank's device does for one node (ShardGradientSum, lib/train/gradient_sum.h): the left
// half's sum, the right half's sum, then right + left.
std::vector<float> DeviceSum(const Vectors& shards, ShardRange node) {
  if (node.hi - node.lo == 1) return shards[node.lo];
  const int mid = ShardTreeSplit(node.lo, node.hi);
  const std::vector<float> left = DeviceSum(shards, {node.lo, mid});
  std::vector<float> sum = DeviceSum(shards, {mid, node.hi});
  for (size_t i = 0; i < sum.size(); ++i) sum[i] += left[i];
  return sum;
}

// N ranks: each sums its nodes, rank 0 adds them up the tree.
std::vector<float> RanksSum(const Vectors& shards, int ranks) {
  const int total = static_cast<int>(shards.size()), block = total / ranks;
  Vectors node_sums;
  for (int r = 0; r < ranks; ++r)
    for (ShardRange node : ShardTreeNodesIn(total, r * block, (r + 1) * block))
      node_sums.push_back(DeviceSum(shards, node));
  std::vector<const float*> nodes;
  for (const auto& v : node_sums) nodes.push_back(v.data());
  std::vector<float> out(shards[0].size());
  SumShardTree(total, ranks, nodes, out.size(), out.data());
  return out;
}

Vectors RandomShards(int count, size_t width, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> normal;
  std::uniform_int_distribution<int> exponent(-12, 12);
  Vectors shards(count, std::vector<float>(width));
  for (auto& v : shards)
    for (float& x : v) x = std::ldexp(normal(rng), exponent(rng));  // wide magnitudes
  return shards;
}

TEST(UnitShards, EveryRankCountGivesTheSameBits) {
  const size_t width = 257;
  for (int total = 1; total <= 24; ++total) {
    const Vectors shards = RandomShards(total, width, 1000 + total);
    const std::vector<float> one = DeviceSum(shards, {0, total});
    for (int ranks = 2; ranks <= total; ++ranks) {
      if (total % ranks != 0) continue;
      const std::vector<float> many = RanksSum(shards, ranks);
      EXPECT_EQ(std::memcmp(one.data(), many.data(), width * sizeof(float)), 0)
          << total << " shards on " << ranks << " ranks";
    }
    EXPECT_EQ(std::memcmp(one.data(), RanksSum(shards, 1).data(), width * sizeof(float)), 0);
  }
}

TEST(UnitShards, TheOrderMatters) {
  // Why the tree: adding the same 8 vectors left to right gives other bits somewhere.
  const Vectors shards = RandomShards(8, 1000, 7);
  const std::vector<float> tree = DeviceSum(shards, {0, 8});
  std::vector<float> sequential = shards[0];
  for (int s = 1; s < 8; ++s)
    for (size_t i = 0; i < sequential.size(); ++i) sequential[i] += shards[s][i];
  EXPECT_NE(std::memcmp(tree.data(), sequential.data(), tree.size() * sizeof(float)), 0);
}

TEST(UnitShards, TreeShape) {
  EXPECT_EQ(ShardTreeSplit(0, 2), 1);
  EXPECT_EQ(ShardTreeSplit(0, 3), 2);
  EXPECT_EQ(ShardTreeSplit(0, 8), 4);
  EXPECT_EQ(ShardTreeSplit(4, 10), 8);
  EXPECT_EQ(ShardTreeNodesIn(6, 0, 6), (std::vector<ShardRange>{{0, 6}}));
  EXPECT_EQ(ShardTreeNodesIn(6, 0, 3), (std::vector<ShardRange>{{0, 2}, {2, 3}}));
  EXPECT_EQ(ShardTreeNodesIn(6, 3, 6), (std::vector<ShardRange>{{3, 4}, {4, 6}}));
  EXPECT_EQ(ShardTreeNodesIn(8, 4, 6), (std::vector<ShardRange>{{4, 6}}));
  EXPECT_EQ(ShardTreeDepth(1), 0);
  EXPECT_EQ(ShardTreeDepth(2), 1);
  EXPECT_EQ(ShardTreeDepth(3), 2);
  EXPECT_EQ(ShardTreeDepth(4), 2);
  EXPECT_EQ(ShardTreeDepth(5), 3);
}

TEST(UnitShards, ShardWindowsIsTheLargestDivisorUpToTheLimit) {
  EXPECT_EQ(ShardWindows(64, 32), 32);  // 1 x 64 and 2 x 32: the same shards
  EXPECT_EQ(ShardWindows(32, 32), 32);
  EXPECT_EQ(ShardWindows(16, 32), 16);
  EXPECT_EQ(ShardWindows(48, 32), 24);
  EXPECT_EQ(ShardWindows(64, 64), 64);
  EXPECT_EQ(ShardWindows(16, 8), 8);
  EXPECT_EQ(ShardWindows(40, 32), 20);
  EXPECT_EQ(ShardWindows(37, 32), 37);  // a prime above the limit: one shard, not 37 of 1
  EXPECT_EQ(ShardWindows(70, 32), 70);  // 14 would be under half the limit
  EXPECT_EQ(ShardWindows(3, 32), 3);
  EXPECT_EQ(ShardWindows(1, 32), 1);
}

}  // namespace
}  // namespace silk
