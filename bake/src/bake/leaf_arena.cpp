// The bake's leaf-buffer arena (leaf_arena.h).
#include "bake/leaf_arena.h"

#include "cloudbake/vdb/page_buffer.h"

namespace cloudbake::bake {
namespace {

// LeafBuffer keeps its value array in a private member and has no constructor taking one.
// An explicit instantiation may name a private member (the language's one exception to
// access checking), so this template, instantiated below with &LeafBuffer<T, 3>::mData,
// hands out a pointer to that member: the compiler checks its name and type and computes
// its offset; nothing about the layout is assumed here.
template <typename Tag, typename Tag::type Member>
struct Access {
    friend typename Tag::type member(Tag) { return Member; }
};
struct FloatValues {
    using type = float* openvdb::tree::LeafBuffer<float, 3>::*;
    friend type member(FloatValues);
};
struct Vec3sValues {
    using type = openvdb::Vec3s* openvdb::tree::LeafBuffer<openvdb::Vec3s, 3>::*;
    friend type member(Vec3sValues);
};
template struct Access<FloatValues, &openvdb::tree::LeafBuffer<float, 3>::mData>;
template struct Access<Vec3sValues, &openvdb::tree::LeafBuffer<openvdb::Vec3s, 3>::mData>;

} // namespace

float*& leafValues(openvdb::tree::LeafBuffer<float, 3>& buffer) { return buffer.*member(FloatValues{}); }
openvdb::Vec3s*& leafValues(openvdb::tree::LeafBuffer<openvdb::Vec3s, 3>& buffer)
{
    return buffer.*member(Vec3sValues{});
}

LeafArena::LeafArena(size_t blockBytes, size_t blocks) : mBlock(blockBytes)
{
    if (blockBytes == 0 || blocks == 0) return;
    // Whole huge pages, aligned and madvised for them (MAP_NORESERVE: the arena is sized for
    // every candidate leaf, most bakes fill a fraction).
    const size_t bytes = blockBytes * blocks;
    mBase = static_cast<char*>(vdb::PageBuffer::mapHuge(bytes, /*noReserve=*/true));
    if (mBase) mBytes = bytes;
}

LeafArena::~LeafArena()
{
    if (mBase) vdb::PageBuffer::unmap(mBase, mBytes < vdb::PageBuffer::kHugePage ? vdb::PageBuffer::kHugePage : mBytes);
}

void* LeafArena::take()
{
    if (!mBase) return nullptr;
    const size_t at = mNext.fetch_add(mBlock, std::memory_order_relaxed);
    return at + mBlock <= mBytes ? mBase + at : nullptr;
}

} // namespace cloudbake::bake
