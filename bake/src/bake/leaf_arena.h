// leaf_arena.h — leaf buffers served from a huge-page arena that the baked grid owns, for a
// bake inside a process whose operator new[] is not the cloudbake executable's (the Python
// module, any consumer of cloudbake::bake).
//
// Why: glibc serves each 2 KiB leaf buffer from the heap of the thread that asks, and grows
// a thread's heap a few pages at a time, so every 4 KiB of fresh leaves is one page fault
// (and its heap never gets a whole 2 MiB range to put a huge page in, even with
// glibc.malloc.hugetlb=1). The executable replaces operator new[] for that reason
// (bake/huge_page_buffers.cpp); a library cannot: libopenvdb is shared with pyopenvdb or
// Blender in the same process, whose buffers must keep coming from and going back to the
// C++ runtime.
//
// So only the bake's own leaves change: each is made without a buffer (OpenVDB's
// PartialCreate) and given a block of the arena, and the grid is handed out through a
// shared pointer whose owner, when the last reference goes, first takes every arena block
// back out of the tree (OpenVDB then deletes nothing it did not allocate) and then unmaps
// the arena. A buffer that replaces a leaf's by allocating (a deep copy, a leaf added) comes
// from new[] as usual, and that one OpenVDB frees. Two things the grid must never meet:
// a tool that swaps leaf buffers (LeafBuffer::swap, LeafManager's auxiliary buffers,
// tools::Filter), which would hand an arena block to delete[]; and a shallow copy of the tree
// that outlives the owner, whose leaves would then read as zero. The tree must therefore not
// be destroyed by anyone but that owner: the bake hands out only that pointer (copies of the
// Grid share it), and the Python module gives out no OpenVDB handle (to_pyopenvdb() reads a
// written file).
#pragma once

#include <openvdb/openvdb.h>

#include <atomic>
#include <cstddef>
#include <memory>
#include <vector>

namespace cloudbake::bake {

class LeafArena {
public:
    // Address space for `blocks` blocks of `blockBytes` (reserved, not committed: untouched
    // blocks cost no memory); empty when the kernel refuses the mapping.
    LeafArena(size_t blockBytes, size_t blocks);
    ~LeafArena();
    LeafArena(const LeafArena&) = delete;
    LeafArena& operator=(const LeafArena&) = delete;

    // The next unused block, or nullptr when the arena is empty or full (the caller then
    // allocates as usual). Thread-safe.
    void* take();
    bool owns(const void* p) const { return p >= mBase && p < mBase + mBytes; }

private:
    char* mBase = nullptr;
    size_t mBytes = 0, mBlock = 0;
    std::atomic<size_t> mNext{0};
};

// A leaf buffer's value array pointer (LeafBuffer's private mData), for the value types the
// bake makes (leaf_arena.cpp explains how it is reached).
float*& leafValues(openvdb::tree::LeafBuffer<float, 3>& buffer);
openvdb::Vec3s*& leafValues(openvdb::tree::LeafBuffer<openvdb::Vec3s, 3>& buffer);

// A leaf without values (PartialCreate) at `origin`, its buffer a block of `arena`; nullptr
// when the arena has no block left.
template <typename LeafT>
std::unique_ptr<LeafT> makeArenaLeaf(LeafArena& arena, const openvdb::Coord& origin)
{
    using V = typename LeafT::ValueType;
    void* block = arena.take();
    if (!block) return nullptr;
    auto leaf = std::make_unique<LeafT>(openvdb::PartialCreate(), origin, V(0), false);
    leafValues(leaf->buffer()) = static_cast<V*>(block);
    return leaf;
}

// Leaves made by makeArenaLeaf but not yet in a grid that owns the arena (the bake's list
// of filled leaves): on destruction (an interrupted or failed bake unwinding) their arena
// blocks are taken out before the leaves are deleted.
template <typename LeafT>
struct ArenaLeavesGuard {
    std::vector<std::unique_ptr<LeafT>>& leaves;
    const LeafArena* arena;
    ~ArenaLeavesGuard()
    {
        if (!arena) return;
        for (std::unique_ptr<LeafT>& leaf : leaves)
            if (leaf && arena->owns(leafValues(leaf->buffer()))) leafValues(leaf->buffer()) = nullptr;
    }
};

// `grid` owned together with `arena`: the returned pointer (and every copy of it) keeps
// both alive; when the last one goes, the arena's blocks are taken out of the tree, the grid
// is destroyed, then the arena unmapped.
template <typename GridT>
std::shared_ptr<GridT> ownWithArena(typename GridT::Ptr grid, std::shared_ptr<LeafArena> arena)
{
    struct Owner {
        std::shared_ptr<LeafArena> arena;  // destroyed last
        typename GridT::Ptr grid;
        ~Owner()
        {
            for (auto leaf = grid->tree().beginLeaf(); leaf; ++leaf) {
                auto& data = leafValues(leaf->buffer());
                if (arena->owns(data)) data = nullptr;
            }
        }
    };
    auto owner = std::make_shared<Owner>();
    owner->arena = std::move(arena);
    owner->grid = std::move(grid);
    return std::shared_ptr<GridT>(owner, owner->grid.get());
}

} // namespace cloudbake::bake
