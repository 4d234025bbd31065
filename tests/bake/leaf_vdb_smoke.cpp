// leaf_vdb_smoke: a LeafGrid written by the lean writer (leaf_vdb.h) from an executable built
// WITHOUT OpenVDB (linked with cloudbake::bake_lean only: Blosc, TBB, cloudbake's common and
// format libraries). leaf_vdb_smoke_test.py reads the file back with pyopenvdb.
//   leaf_vdb_smoke OUT.vdb [half]
// Leaf i (0..39): origin (8i - 160, 4096 (i mod 3) - 4096, -8 (7i mod 23)); voxel n active
// when i == 0 or (n + i) mod 3 != 0, holding 0.25 + ((31 x + 17 y + 7 z) mod 101) / 64 at
// its index (x, y, z) (exact in half floats); one more leaf at (800, 800, 800) with no active voxel.
#include "cloudbake/bake/leaf_grid.h"
#include "cloudbake/bake/leaf_vdb.h"
#include "cloudbake/error.h"

#include <cstdio>
#include <cstring>
#include <exception>

using namespace cloudbake;
using namespace cloudbake::bake;

int main(int argc, char** argv)
{
    if (argc < 2) {
        std::fprintf(stderr, "usage: leaf_vdb_smoke OUT.vdb [half]\n");
        return 2;
    }
    const bool half = argc > 2 && std::strcmp(argv[2], "half") == 0;
    try {
        LeafGrid g(41, 0.5);
        for (int i = 0; i < 40; ++i) {
            LeafData& d = g.add();
            std::memset(d.mask, 0, sizeof d.mask);
            const int32_t o[3] = {8 * i - 160, 4096 * (i % 3) - 4096, -8 * ((7 * i) % 23)};
            std::memcpy(d.origin, o, sizeof o);
            for (int n = 0; n < 512; ++n) {
                d.values[n] = 0.0f;
                if (i != 0 && (n + i) % 3 == 0) continue;
                const int x = o[0] + n / 64, y = o[1] + (n / 8) % 8, z = o[2] + n % 8;
                const long h = ((31L * x + 17L * y + 7L * z) % 101 + 101) % 101;
                d.values[n] = 0.25f + float(h) / 64.0f;
                d.mask[n / 64] |= uint64_t(1) << (n % 64);
            }
        }
        LeafData& empty = g.add();
        std::memset(empty.mask, 0, sizeof empty.mask);
        std::memset(empty.values, 0, sizeof empty.values);
        empty.origin[0] = empty.origin[1] = empty.origin[2] = 800;
        g.sortTreeOrder();
        GridMetadata meta;
        meta.name = "smoke";
        meta.source = "{}";
        meta.sourceKind = "template";
        meta.voxelSize = 0.5;
        const LeafGridStats st = leafGridStats(g);
        const size_t bytes = writeLeafGrid(g, meta, argv[1], half, {});
        std::printf("%zu bytes, %llu active voxels\n", bytes, static_cast<unsigned long long>(st.activeVoxels));
    } catch (const Error& e) {
        std::fprintf(stderr, "leaf_vdb_smoke: %s\n", e.what());
        return int(e.code());
    } catch (const std::exception& e) {
        std::fprintf(stderr, "leaf_vdb_smoke: %s\n", e.what());
        return 1;
    }
    return 0;
}
