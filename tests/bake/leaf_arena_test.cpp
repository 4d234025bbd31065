// The in-memory bake's leaf arena (bake/src/bake/leaf_arena.h): the same grid as the heap's,
// alive as long as any pointer to it, and freed, finished or interrupted, without OpenVDB
// ever deleting an arena block (under the sanitizer pass, AddressSanitizer reports any such
// delete[] as a bad free).
#include "bake/leaf_arena.h"
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/vdb_io.h"
#include "cloudbake/error.h"
#include "cloudbake/progress.h"
#include "test_helpers.h"

#include <gtest/gtest.h>
#include <openvdb/openvdb.h>

using namespace cloudbake;
using namespace cloudbake::bake;
using cloudbake::bake::testing::makeField;
using cloudbake::bake::testing::makeTemplate;

namespace {

const std::vector<Ellipsoid> kCloud = {{{0, 1200, 0}, {300, 150, 200}}, {{150, 1300, 50}, {180, 130, 150}}};

GridMetadata metaFor(double vs)
{
    GridMetadata m;
    m.name = "test";
    m.source = "{}";
    m.sourceKind = "template";
    m.voxelSize = vs;
    return m;
}

openvdb::FloatGrid::Ptr gridOf(const BakedGrid& g) { return std::static_pointer_cast<openvdb::FloatGrid>(g.grid); }

// Whether every leaf's values lie in one block of 2 KiB apart from the others' (the arena's
// layout) rather than wherever the heap put them: the arena packs them.
size_t leavesInOneRange(const openvdb::FloatGrid& grid)
{
    const float* lo = nullptr;
    const float* hi = nullptr;
    size_t n = 0;
    for (auto leaf = grid.tree().cbeginLeaf(); leaf; ++leaf, ++n) {
        const float* p = leaf->buffer().data();
        if (!lo || p < lo) lo = p;
        if (!hi || p > hi) hi = p;
    }
    return n == 0 ? 0 : size_t(hi - lo) / 512 + 1 == n ? n : 0;
}

} // namespace

TEST(LeafArena, BakeEqualsTheHeapsBake)
{
    const Template t = makeTemplate(kCloud);
    const DensityField f = makeField(t, 8.0);
    const BakedGrid heap = bakeGrid(f, 8.0, nullptr, SourceRef{});
    const BakedGrid arena = bakeGrid(f, 8.0, nullptr, SourceRef{}, nullptr, false, 24.0, /*arenaBuffers=*/true);
    ASSERT_GT(arena.leafCount, 10u);
    EXPECT_EQ(arena.leafCount, heap.leafCount);
    EXPECT_EQ(arena.activeVoxels, heap.activeVoxels);
    EXPECT_EQ(serializeGrid(arena, metaFor(8.0), OutputFormat::Vdb, false),
              serializeGrid(heap, metaFor(8.0), OutputFormat::Vdb, false));
    // The arena's leaves are packed side by side; the heap's are not.
    EXPECT_EQ(leavesInOneRange(*gridOf(arena)), arena.leafCount);
    EXPECT_EQ(leavesInOneRange(*gridOf(heap)), 0u);
}

TEST(LeafArena, VelocityBakeEqualsTheHeapsBake)
{
    // The density's leaves in the arena, the velocity's (grown by its shell afterwards) not.
    const Template t = makeTemplate(kCloud);
    const DensityField f = makeField(t, 8.0);
    const BakedGrid heap = bakeGrid(f, 8.0, nullptr, SourceRef{}, nullptr, true);
    const BakedGrid arena = bakeGrid(f, 8.0, nullptr, SourceRef{}, nullptr, true, 24.0, /*arenaBuffers=*/true);
    ASSERT_TRUE(arena.velocity && heap.velocity);
    GridMetadata meta = metaFor(8.0);
    meta.frame = 1;
    EXPECT_EQ(serializeGrid(arena, meta, OutputFormat::Vdb, false), serializeGrid(heap, meta, OutputFormat::Vdb, false));
}

TEST(LeafArena, GridLivesAsLongAsAnyPointerToIt)
{
    const Template t = makeTemplate(kCloud);
    openvdb::FloatGrid::Ptr kept;
    openvdb::FloatGrid::Ptr copy;
    std::vector<std::pair<openvdb::Coord, float>> expected;
    {
        const BakedGrid g = bakeGrid(makeField(t, 8.0), 8.0, nullptr, SourceRef{}, nullptr, false, 24.0, true);
        kept = gridOf(g);
        copy = kept->deepCopy();  // an independent tree, its values from new[]
        for (auto v = kept->cbeginValueOn(); v; ++v) expected.emplace_back(v.getCoord(), *v);
    }
    ASSERT_FALSE(expected.empty());
    // The BakedGrid is gone; `kept` shares its owner, so the arena is still mapped.
    auto acc = kept->getConstAccessor();
    for (const auto& [c, value] : expected) ASSERT_EQ(acc.getValue(c), value) << c;
    kept.reset();  // the last pointer: blocks taken back, grid deleted, arena unmapped
    auto copyAcc = copy->getConstAccessor();
    for (const auto& [c, value] : expected) ASSERT_EQ(copyAcc.getValue(c), value) << c;
}

TEST(LeafArena, InterruptedBakeFreesItsLeaves)
{
    const Template t = makeTemplate(kCloud);
    const DensityField f = makeField(t, 4.0);
    ProgressSink sink;
    sink.stop = true;  // the first finished leaf throws, after it was made in the arena
    Progress progress("baking", countCandidateLeaves(f, 4.0), true, &sink);
    try {
        bakeGrid(f, 4.0, &progress, SourceRef{}, nullptr, true, 24.0, /*arenaBuffers=*/true);
        FAIL() << "the bake was not interrupted";
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Interrupted);
    }
    EXPECT_GT(sink.done.load(), 0u);
}

TEST(LeafArena, FullArenaFallsBackToTheHeap)
{
    LeafArena arena(2048, 3);
    void* a = arena.take();
    void* b = arena.take();
    void* c = arena.take();
    ASSERT_TRUE(a && b && c);
    EXPECT_EQ(static_cast<char*>(b) - static_cast<char*>(a), 2048);
    EXPECT_TRUE(arena.owns(c));
    EXPECT_EQ(arena.take(), nullptr);  // full: the bake then allocates the leaf as usual
    LeafArena empty(2048, 0);
    EXPECT_EQ(empty.take(), nullptr);
}
