// The lean bake's grid: leaves in one mapping, sorted into OpenVDB's tree order (see leaf_grid.h).
#include "cloudbake/bake/leaf_grid.h"

#include <tbb/parallel_sort.h>

#include <sys/mman.h>

#include <algorithm>
#include <new>
#include <stdexcept>
#include <tuple>

namespace cloudbake::bake {

bool treeOrderLess(const int32_t a[3], const int32_t b[3])
{
    const auto key = [](const int32_t o[3]) {
        constexpr int32_t kRoot = ~int32_t(4095);
        const auto u = [](int32_t v) { return uint32_t(v); };
        const uint32_t upper = ((u(o[0]) & 4095u) >> 7) << 10 | ((u(o[1]) & 4095u) >> 7) << 5 | (u(o[2]) & 4095u) >> 7;
        const uint32_t lower = ((u(o[0]) & 127u) >> 3) << 8 | ((u(o[1]) & 127u) >> 3) << 4 | (u(o[2]) & 127u) >> 3;
        return std::make_tuple(o[0] & kRoot, o[1] & kRoot, o[2] & kRoot, upper, lower);
    };
    return key(a) < key(b);
}

LeafGrid::LeafGrid(size_t capacity, double voxelSize) : mCapacity(capacity), mVoxelSize(voxelSize)
{
    if (capacity == 0) return;
    if (capacity > size_t(UINT32_MAX)) throw std::length_error("leaf grid: more than 2^32 leaves");
    const size_t huge = size_t(2) << 20;
    mMapBytes = (capacity * sizeof(LeafData) + huge - 1) / huge * huge + huge;  // room to align to 2 MiB
    void* p = ::mmap(nullptr, mMapBytes, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
    if (p == MAP_FAILED) throw std::bad_alloc();
    mMap = p;
    char* base = reinterpret_cast<char*>((reinterpret_cast<uintptr_t>(p) + huge - 1) / huge * huge);
#ifdef MADV_HUGEPAGE
    // Advice only (failure is fine): on this project's VMs a 4 KiB page fault costs several
    // microseconds, one per two leaves; a 2 MiB page is one fault per thousand leaves.
    ::madvise(base, mMapBytes - size_t(base - static_cast<char*>(p)), MADV_HUGEPAGE);
#endif
    mLeaves = reinterpret_cast<LeafData*>(base);
}

LeafGrid::~LeafGrid()
{
    if (mMap) ::munmap(mMap, mMapBytes);
}

LeafData& LeafGrid::add()
{
    const size_t i = mCount.fetch_add(1);
    if (i >= mCapacity) throw std::logic_error("leaf grid: more leaves than its capacity");
    return *new (&mLeaves[i]) LeafData;
}

void LeafGrid::sortTreeOrder()
{
    const size_t n = mCount.load();
    mOrder.resize(n);
    for (size_t i = 0; i < n; ++i) mOrder[i] = uint32_t(i);
    // Origins are unique, so the order is total: the same for any thread count.
    tbb::parallel_sort(mOrder.begin(), mOrder.end(),
                       [&](uint32_t a, uint32_t b) { return treeOrderLess(mLeaves[a].origin, mLeaves[b].origin); });
}

} // namespace cloudbake::bake
