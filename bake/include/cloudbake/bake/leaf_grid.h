// cloudbake/bake/leaf_grid.h — a baked grid without OpenVDB: its non-empty 8³ leaves in
// OpenVDB's leaf layout, and nothing else.
//
// A bake's grid is nothing but leaves (no tiles, background 0, fog volume, linear transform
// with the voxel size): the rest of an OpenVDB tree (the root table and the two internal
// levels) follows from the leaves' origins. The lean bake (leaf_bake.h) fills a LeafGrid and
// its writer (leaf_vdb.h) writes the .vdb bytes OpenVDB's tree of the same leaves would, so
// the `cloudbake` executable bakes and writes without loading libopenvdb (whose start-up,
// tens of milliseconds of symbol binding, is a third of a small bake).
//
// Storage: one anonymous mapping sized for the most leaves the bake may fill (its candidate
// leaves), in transparent huge pages where the kernel has them; only the pages leaves are
// written into cost memory. add() is thread-safe (a bump of one counter), so the leaves come
// in whatever order the threads fill them; sortTreeOrder() then puts them in OpenVDB's tree
// order, the order the writer needs, which is the same for any thread count.
// This header does not include OpenVDB.
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <vector>

namespace cloudbake::bake {

// One leaf as OpenVDB's tree::LeafNode<float, 3> holds it. Voxel (x, y, z) of the leaf (each
// 0..7, relative to the origin) is offset n = 64·x + 8·y + z: its value is values[n], and it
// is active when bit n % 64 of mask[n / 64] is set (util::NodeMask<3>'s words). Inactive
// voxels hold 0, the background.
struct LeafData {
    uint64_t mask[8];
    float values[512];
    int32_t origin[3];  // the leaf's first voxel, each a multiple of 8
    int32_t pad = 0;
};

// OpenVDB's depth-first order of the leaves of a Tree<RootNode<InternalNode<InternalNode<
// LeafNode<float, 3>, 4>, 5>>> (FloatTree): by root key (origin & ~4095, compared x, then y,
// then z, as signed integers), then by the child offset in the 4096³ node
// (((x & 4095) >> 7) << 10 | ((y & 4095) >> 7) << 5 | (z & 4095) >> 7), then by the child
// offset in the 128³ node (((x & 127) >> 3) << 8 | ((y & 127) >> 3) << 4 | (z & 127) >> 3).
bool treeOrderLess(const int32_t a[3], const int32_t b[3]);

class LeafGrid {
public:
    // Room for `capacity` leaves (address space only until they are written).
    explicit LeafGrid(size_t capacity, double voxelSize);
    ~LeafGrid();
    LeafGrid(const LeafGrid&) = delete;
    LeafGrid& operator=(const LeafGrid&) = delete;

    // A leaf to fill (thread-safe); std::logic_error past the capacity.
    LeafData& add();
    // Put the leaves in tree order (treeOrderLess); after add() is done, once.
    void sortTreeOrder();

    size_t size() const { return mOrder.empty() ? mCount.load() : mOrder.size(); }
    // Leaf i: in tree order after sortTreeOrder(), else in the order they were added.
    const LeafData& operator[](size_t i) const { return mLeaves[mOrder.empty() ? i : mOrder[i]]; }
    double voxelSize() const { return mVoxelSize; }

private:
    LeafData* mLeaves = nullptr;
    size_t mCapacity = 0, mMapBytes = 0;
    void* mMap = nullptr;
    std::atomic<size_t> mCount{0};
    std::vector<uint32_t> mOrder;
    double mVoxelSize;
};

} // namespace cloudbake::bake
