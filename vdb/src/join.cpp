// join.cpp — decoded trees with disjoint leaves joined into one (see tree.h's joinTrees).
#include "cloudbake/vdb/tree.h"

#include "topology.h"

#include "cloudbake/error.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <sys/mman.h>
#include <map>
#include <string>
#include <utility>
#include <vector>

namespace cloudbake::vdb {

namespace {

// Joins decoded trees whose leaves are disjoint (the tiles of one bake) into one tree, in the
// reader's order: root entries by origin, then children by offset (tree order).
class TreeJoiner {
public:
    TreeJoiner(const std::vector<const FogGridData*>& grids, FogTree& out, bool mergeLeaves, bool consume)
        : mTree(out), mGrids(grids), mMerge(mergeLeaves), mConsume(consume), mReleased(grids.size(), 0)
    {
    }

    void join(FogGridData& out)
    {
        // Memory is given back only from grids whose leaves lie in the order the join meets them.
        mOrdered.assign(mGrids.size(), false);
        for (size_t g = 0; mConsume && g < mGrids.size(); ++g) mOrdered[g] = inTreeOrder(tree(g));
        // Root entries of every grid, by origin.
        std::map<std::array<int32_t, 3>, std::vector<std::pair<size_t, const FogTree::RootEntry*>>> roots;
        for (size_t g = 0; g < mGrids.size(); ++g)
            for (const FogTree::RootEntry& e : tree(g).root) roots[{e.x, e.y, e.z}].push_back({g, &e});
        // Count, allocate, fill.
        size_t nUpper = 0, nLower = 0, nLeaf = 0;
        for (const auto& [key, entries] : roots) {
            std::vector<std::pair<size_t, const FogTree::Upper*>> ups;
            for (const auto& [g, e] : entries)
                if (e->upper >= 0) ups.push_back({g, &tree(g).uppers[size_t(e->upper)]});
            if (ups.empty()) continue;
            ++nUpper;
            for (uint32_t bit = 0; bit < UpperLevel::kCount; ++bit) {
                bool any = false;
                for (const auto& [g, up] : ups)
                    if (up->child[bit] >= 0) {
                        any = true;
                        const FogTree::Lower& low = tree(g).lowers[size_t(up->child[bit])];
                        for (uint32_t lb = 0; lb < LowerLevel::kCount; ++lb) nLeaf += low.child[lb] >= 0;
                    }
                nLower += any;
            }
        }
        FogTree& t = out.tree;
        t.background = tree(0).background;
        bool partial = false;
        for (size_t g = 0; g < mGrids.size(); ++g) partial = partial || !tree(g).stubOf.empty();
        // Merged leaves make nLeaf an upper bound; the unused room is never touched.
        t.allocate(nUpper, nLower, nLeaf, partial || mMerge);
        std::vector<LeafChunk> chunks;
        chunks.reserve(nLeaf);
        for (const auto& [key, entries] : roots) {
            FogTree::RootEntry root;
            root.x = key[0], root.y = key[1], root.z = key[2];
            std::vector<std::pair<size_t, const FogTree::Upper*>> ups;
            const FogTree::RootEntry* tileEntry = nullptr;
            for (const auto& [g, e] : entries) {
                if (e->upper >= 0) ups.push_back({g, &tree(g).uppers[size_t(e->upper)]});
                else if (e->active || e->value != t.background) tileEntry = claim(tileEntry, e, g, key.data());
            }
            if (ups.empty()) {
                const FogTree::RootEntry& e = tileEntry ? *tileEntry : *entries.front().second;
                root.value = e.value, root.active = e.active;
                t.root.push_back(root);
                continue;
            }
            if (tileEntry) overlap(key.data(), "an active root tile and a node");
            root.upper = int32_t(t.upperCount);
            FogTree::Upper& up = t.uppers[t.upperCount++];
            const int32_t origin[3] = {key[0], key[1], key[2]};
            for (uint32_t bit = 0; bit < UpperLevel::kCount; ++bit) joinUpperSlot(up, bit, ups, origin, chunks);
            t.root.push_back(root);
        }
        t.leafCount = chunks.size();
        if (!t.stubOf.empty()) t.stubOf.resize(t.leafCount, -1);
        out.leavesDecoded = 0;
        out.bytesDecoded = 0;
        out.leavesInFile = 0;
        for (const FogGridData* g : mGrids) out.bytesDecoded += g->bytesDecoded, out.leavesInFile += g->leavesInFile;
        for (size_t i = 0; i < t.leafCount; ++i) out.leavesDecoded += t.decoded(i);
        summarizeTree(chunks, out);
    }

private:
    const FogTree& tree(size_t g) const { return mGrids[g]->tree; }

    [[noreturn]] void overlap(const int32_t at[3], const std::string& what, size_t a = 0, size_t b = 1) const
    {
        throwInput(mGrids[a]->path + " and " + mGrids[b]->path + " overlap at index [" + std::to_string(at[0]) + ", " +
                   std::to_string(at[1]) + ", " + std::to_string(at[2]) + "] (" + what +
                   "): only grids with disjoint leaves, such as the tiles of one bake, can be rendered together");
    }

    template <typename T>
    const T* claim(const T* held, const T* e, size_t g, const int32_t at[3])
    {
        if (held) overlap(at, "two active tiles", mHeldGrid, g);
        mHeldGrid = g;
        return e;
    }

    void joinUpperSlot(FogTree::Upper& up, uint32_t bit, const std::vector<std::pair<size_t, const FogTree::Upper*>>& ups,
                       const int32_t origin[3], std::vector<LeafChunk>& chunks)
    {
        FogTree& t = mOut();
        int32_t lo[3];
        UpperLevel::coordOf(origin, bit, lo);
        std::vector<std::pair<size_t, const FogTree::Lower*>> lows;
        float tile = t.background;
        bool active = false, haveTile = false;
        for (const auto& [g, u] : ups) {
            if (u->child[bit] >= 0) lows.push_back({g, &tree(g).lowers[size_t(u->child[bit])]});
            else if (FogTree::bit(u->tileActive, bit) || u->tile[bit] != t.background) {
                if (haveTile) overlap(lo, "two tiles", mHeldGrid, g);
                haveTile = true, mHeldGrid = g;
                tile = u->tile[bit], active = FogTree::bit(u->tileActive, bit);
            }
        }
        up.tile[bit] = tile;
        if (lows.empty()) {
            up.child[bit] = -1;
            if (active) up.tileActive[bit >> 6] |= uint64_t(1) << (bit & 63);
            return;
        }
        if (haveTile) overlap(lo, "a tile and a node", mHeldGrid, lows.front().first);
        up.tile[bit] = 0.f;  // a child's slot (as the reader leaves it)
        up.child[bit] = int32_t(t.lowerCount);
        FogTree::Lower& low = t.lowers[t.lowerCount++];
        uint64_t childMask[LowerLevel::kMaskWords] = {}, valueMask[LowerLevel::kMaskWords] = {};
        for (uint32_t lb = 0; lb < LowerLevel::kCount; ++lb) {
            int32_t l[3];
            LowerLevel::coordOf(lo, lb, l);
            const FogTree::Leaf* leaf = nullptr;
            size_t leafGrid = 0, leafIndex = 0;
            std::vector<std::pair<size_t, size_t>> more;  // further leaves at l (mMerge)
            float v = t.background;
            bool on = false, held = false;
            for (const auto& [g, src] : lows) {
                if (src->child[lb] >= 0) {
                    if (leaf && mMerge) {
                        more.push_back({g, size_t(src->child[lb])});
                        continue;
                    }
                    if (leaf) overlap(l, "two leaves", leafGrid, g);
                    leafIndex = size_t(src->child[lb]);
                    leaf = &tree(g).leaves[leafIndex], leafGrid = g;
                } else if (FogTree::bit(src->tileActive, lb) || src->tile[lb] != t.background) {
                    if (held) overlap(l, "two tiles", mHeldGrid, g);
                    held = true, mHeldGrid = g;
                    v = src->tile[lb], on = FogTree::bit(src->tileActive, lb);
                }
            }
            if (leaf && held) overlap(l, "a tile and a leaf", mHeldGrid, leafGrid);
            if (leaf) {
                low.child[lb] = int32_t(chunks.size());
                low.tile[lb] = 0.f;
                copyLeaf(leafGrid, leafIndex, more, chunks.size());
                release(leafGrid, leafIndex);
                for (const auto& [mg, mi] : more) release(mg, mi);
                LeafChunk c;
                c.origin[0] = l[0], c.origin[1] = l[1], c.origin[2] = l[2];
                chunks.push_back(c);
                childMask[lb >> 6] |= uint64_t(1) << (lb & 63);
                valueMask[lb >> 6] |= uint64_t(1) << (lb & 63);
            } else {
                low.child[lb] = -1;
                low.tile[lb] = v;
                if (on) valueMask[lb >> 6] |= uint64_t(1) << (lb & 63);
            }
        }
        setLowerMasks(low, childMask, valueMask);
    }

    // Leaf `index` of grid `g` (and, merged into it, the `more` leaves at the same origin)
    // into the joined tree's leaf `to`. A leaf not decoded stays so (its mask beside the tree,
    // its slot untouched); leaves are merged voxel by voxel. A coarse level's leaf that two
    // tiles share holds each tile's own voxels, and a voxel that straddles the cut between
    // them (2^l wider than the tiles' block) is active in both, each holding its own children's
    // share of the box mean (the others counted as 0): their sum, in the grids' order, is the
    // merged file's voxel up to rounding.
    void copyLeaf(size_t g, size_t index, const std::vector<std::pair<size_t, size_t>>& more, size_t to)
    {
        FogTree& t = mOut();
        bool decoded = tree(g).decoded(index);
        for (const auto& [mg, mi] : more) decoded = decoded && tree(mg).decoded(mi);
        uint64_t mask[LeafLevel::kMaskWords];
        std::copy_n(tree(g).valueMask(index), LeafLevel::kMaskWords, mask);
        for (const auto& [mg, mi] : more) {
            const uint64_t* m = tree(mg).valueMask(mi);
            for (uint32_t w = 0; w < LeafLevel::kMaskWords; ++w) mask[w] |= m[w];
        }
        if (!decoded) {
            if (t.stubOf.size() < to + 1) t.stubOf.resize(to + 1, -1);
            t.stubOf[to] = int32_t(t.stubMasks.size() / LeafLevel::kMaskWords);
            t.stubMasks.insert(t.stubMasks.end(), mask, mask + LeafLevel::kMaskWords);
            return;
        }
        if (!t.stubOf.empty() && t.stubOf.size() < to + 1) t.stubOf.resize(to + 1, -1);
        FogTree::Leaf& dst = t.leaves[to];
        dst = tree(g).leaves[index];
        for (const auto& [mg, mi] : more) {
            const FogTree::Leaf& src = tree(mg).leaves[mi];
            for (uint32_t n = 0; n < LeafLevel::kCount; ++n) {
                if (!FogTree::bit(src.valueMask, n)) continue;
                dst.values[n] = FogTree::bit(dst.valueMask, n) ? dst.values[n] + src.values[n] : src.values[n];
                dst.valueMask[n >> 6] |= uint64_t(1) << (n & 63);
            }
        }
        std::copy_n(mask, LeafLevel::kMaskWords, dst.valueMask);
    }

    // With mConsume: grid g's leaves before `index` are copied (a grid's leaves are met in their
    // own order), so the whole huge pages under them go back to the kernel.
    void release(size_t g, size_t index)
    {
        if (!mConsume || !mOrdered[g]) return;
        const FogTree& src = tree(g);
        const uintptr_t base = reinterpret_cast<uintptr_t>(src.leaves), page = PageBuffer::kHugePage;
        const uintptr_t done = base + index * sizeof(FogTree::Leaf);
        const uintptr_t from = std::max((base + page - 1) / page * page, mReleased[g]), to = done / page * page;
        if (to < from + 16 * page) return;  // in steps of 32 MiB at least
        ::madvise(reinterpret_cast<void*>(from), to - from, MADV_DONTNEED);
        mReleased[g] = to;
    }

    // Are the tree's leaves indexed in tree order (root entries by origin, children by offset),
    // as the reader lays them out?
    static bool inTreeOrder(const FogTree& t)
    {
        int64_t last = -1;
        for (const FogTree::RootEntry& e : t.root) {
            if (e.upper < 0) continue;
            const FogTree::Upper& up = t.uppers[size_t(e.upper)];
            for (uint32_t a = 0; a < UpperLevel::kCount; ++a) {
                if (up.child[a] < 0) continue;
                const FogTree::Lower& low = t.lowers[size_t(up.child[a])];
                for (uint32_t b = 0; b < LowerLevel::kCount; ++b) {
                    if (low.child[b] < 0) continue;
                    if (low.child[b] <= last) return false;
                    last = low.child[b];
                }
            }
        }
        return true;
    }

    FogTree& mOut() { return mTree; }

    FogTree& mTree;
    const std::vector<const FogGridData*>& mGrids;
    bool mMerge = false, mConsume = false;
    std::vector<uintptr_t> mReleased;  // per grid: its leaves' memory below this address is given back
    std::vector<bool> mOrdered;
    size_t mHeldGrid = 0;
};

} // namespace

void joinTrees(const std::vector<const FogGridData*>& grids, FogGridData& out, bool mergeLeaves, bool consume)
{
    TreeJoiner(grids, out.tree, mergeLeaves, consume).join(out);
}

} // namespace cloudbake::vdb
