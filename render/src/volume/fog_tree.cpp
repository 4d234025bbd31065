// The leaves' zero stencils (fog_tree.h): which trilinear samples cannot be > 0.
#include "volume/fog_tree.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <array>
#include <vector>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace cloudbake::render {

namespace {

using Bits = std::array<uint64_t, LeafLevel::kMaskWords>;  // word x, bit y·8 + z
static_assert(LeafLevel::kDim == 8 && LeafLevel::kMaskWords == 8, "one 64-bit word per x slice of an 8³ leaf");

// Per voxel: is its value > 0 (NaN is not).
Bits positive(const FogTree::Leaf& leaf)
{
    Bits b{};
    for (uint32_t x = 0; x < 8; ++x) {
        uint64_t w = 0;
#if defined(__SSE2__)
        const __m128 zero = _mm_setzero_ps();
        for (uint32_t n = 0; n < 64; n += 4)
            w |= uint64_t(uint32_t(_mm_movemask_ps(_mm_cmpgt_ps(_mm_loadu_ps(leaf.values + x * 64 + n), zero)))) << n;
#else
        for (uint32_t n = 0; n < 64; ++n) w |= uint64_t(leaf.values[x * 64 + n] > 0.f) << n;
#endif
        b[x] = w;
    }
    return b;
}

// B | B at (x, y, z + 1), the last z from the next block's first.
Bits orNextZ(const Bits& b, const Bits& next)
{
    constexpr uint64_t kZ7 = 0x8080808080808080ull, kZ0 = 0x0101010101010101ull;
    Bits o;
    for (int x = 0; x < 8; ++x) o[size_t(x)] = b[size_t(x)] | ((b[size_t(x)] >> 1) & ~kZ7) | ((next[size_t(x)] & kZ0) << 7);
    return o;
}

// B | B at (x, y + 1, z), the last y from the next block's first.
Bits orNextY(const Bits& b, const Bits& next)
{
    Bits o;
    for (int x = 0; x < 8; ++x) o[size_t(x)] = b[size_t(x)] | (b[size_t(x)] >> 8) | ((next[size_t(x)] & 0xffu) << 56);
    return o;
}

// B | B at (x + 1, y, z), the last x from the next block's first.
Bits orNextX(const Bits& b, const Bits& next)
{
    Bits o;
    for (int x = 0; x < 8; ++x) o[size_t(x)] = b[size_t(x)] | (x < 7 ? b[size_t(x) + 1] : next[0]);
    return o;
}

} // namespace

void markZeroStencils(FogTree& tree)
{
    const size_t n = tree.leafCount;
    if (!n) return;
    // Each leaf's origin (a walk over the tree) and its positive voxels.
    std::vector<std::array<int32_t, 3>> origin(n);
    for (const FogTree::RootEntry& e : tree.root) {
        if (e.upper < 0) continue;
        const FogTree::Upper& up = tree.uppers[size_t(e.upper)];
        const int32_t uo[3] = {e.x, e.y, e.z};
        for (uint32_t a = 0; a < UpperLevel::kCount; ++a) {
            if (up.child[a] < 0) continue;
            const FogTree::Lower& low = tree.lowers[size_t(up.child[a])];
            int32_t lo[3];
            UpperLevel::coordOf(uo, a, lo);
            for (uint32_t b = 0; b < LowerLevel::kCount; ++b)
                if (low.child[b] >= 0) LowerLevel::coordOf(lo, b, origin[size_t(low.child[b])].data());
        }
    }
    std::vector<Bits> pos(n);
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 64), [&](const tbb::blocked_range<size_t>& r) {
        // A leaf a partial read did not decode counts as positive everywhere: its neighbours'
        // stencils stay unknown (never wrongly zero), and its own slot is not touched.
        for (size_t i = r.begin(); i < r.end(); ++i) {
            if (tree.decoded(i)) pos[i] = positive(tree.leaves[i]);
            else pos[i].fill(~uint64_t(0));
        }
    });
    // The stencil at voxel v reads v + {0, 1}³: OR the positive voxels over +z, +y, +x, each
    // across the far face from the neighbouring block (a leaf's voxels, or a tile's or the
    // background's value everywhere).
    tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 64), [&](const tbb::blocked_range<size_t>& r) {
        FogAccessor acc(tree);
        for (size_t i = r.begin(); i < r.end(); ++i) {
            if (!tree.decoded(i)) continue;
            const int32_t* o = origin[i].data();
            Bits nb[8];  // nb[(dx << 2) | (dy << 1) | dz]: the block at o + 8·(dx, dy, dz)
            nb[0] = pos[i];
            for (int c = 1; c < 8; ++c) {
                const int32_t x = o[0] + 8 * ((c >> 2) & 1), y = o[1] + 8 * ((c >> 1) & 1), z = o[2] + 8 * (c & 1);
                if (const FogTree::Leaf* leaf = acc.probeLeaf(x, y, z)) {
                    nb[c] = pos[size_t(leaf - tree.leaves)];
                } else {
                    const uint64_t all = acc.getValue(x, y, z) > 0.f ? ~uint64_t(0) : 0;
                    nb[c].fill(all);
                }
            }
            const Bits y0 = orNextY(orNextZ(nb[0], nb[1]), orNextZ(nb[2], nb[3]));
            const Bits y1 = orNextY(orNextZ(nb[4], nb[5]), orNextZ(nb[6], nb[7]));
            const Bits any = orNextX(y0, y1);
            for (size_t w = 0; w < LeafLevel::kMaskWords; ++w) tree.leaves[i].zeroStencil[w] = ~any[w];
        }
    });
}

} // namespace cloudbake::render
