#include "ooc/vertex_triangles.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace ooc {
namespace {

TEST(VertexTriangles, RowsHoldEachKeysItemsInEmissionOrder) {
  std::mt19937 rng(7);
  std::uniform_int_distribution<uint32_t> key(0, 40);
  std::vector<std::pair<uint32_t, uint32_t>> pairs;
  for (uint32_t i = 0; i < 500; ++i) pairs.push_back({key(rng), i % 97});
  std::vector<uint32_t> first, list;
  group_into_rows(45, [&](auto&& emit) {
    for (const auto& [k, item] : pairs) emit(k, item);
  }, first, list);
  ASSERT_EQ(first.size(), 46u);
  EXPECT_EQ(first.front(), 0u);
  EXPECT_EQ(first.back(), pairs.size());
  ASSERT_EQ(list.size(), pairs.size());
  for (uint32_t k = 0; k < 45; ++k) {
    std::vector<uint32_t> want;
    for (const auto& [pk, item] : pairs)
      if (pk == k) want.push_back(item);
    EXPECT_EQ(std::vector<uint32_t>(list.begin() + first[k], list.begin() + first[k + 1]), want) << k;
  }
  // Reused vectors are overwritten, and no pairs give empty rows.
  group_into_rows(3, [](auto&&) {}, first, list);
  EXPECT_EQ(first, (std::vector<uint32_t>{0, 0, 0, 0}));
  EXPECT_TRUE(list.empty());
}

TEST(VertexTriangles, FansListEveryCornerInTriangleOrder) {
  // A fan of three triangles around vertex 0, one of which repeats a vertex, and an unused vertex 5.
  const std::vector<Triangle> triangles = {{0, 1, 2}, {0, 2, 3}, {3, 0, 3}};
  const VertexTriangles fans(triangles, 6);
  EXPECT_EQ(std::vector<uint32_t>(fans.around(0).begin(), fans.around(0).end()), (std::vector<uint32_t>{0, 1, 2}));
  EXPECT_EQ(std::vector<uint32_t>(fans.around(3).begin(), fans.around(3).end()), (std::vector<uint32_t>{1, 2, 2}));
  EXPECT_EQ(std::vector<uint32_t>(fans.around(2).begin(), fans.around(2).end()), (std::vector<uint32_t>{0, 1}));
  EXPECT_TRUE(fans.around(4).empty());
  EXPECT_TRUE(fans.around(5).empty());
}

}  // namespace
}  // namespace ooc
