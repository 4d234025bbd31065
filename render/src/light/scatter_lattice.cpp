// The multiple-scattering field's lattice: light/scatter_lattice.h.
#include "light/scatter_lattice.h"

#include "volume/fog_tree.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <climits>
#include <cstring>

namespace cloudbake::render::scatter {

namespace {

// Cells of at least kMinCell voxels, about kTargetCells of them holding density (the photon
// budget is spread over those), at most kMaxLatticeCells in the box.
constexpr double kMinCell = 2.0;
constexpr double kTargetCells = 24576.0;
constexpr double kMaxLatticeCells = double(1 << 24);
// Fixed point of the cells' density mass (a cell of 6³ voxels of density 100 is far within).
constexpr double kMassFixed = 268435456.0;
constexpr int kDim = int(LeafLevel::kDim);
// A leaf's voxels reach the cells from cellOf(o − 1) on, at most kLeafCells per axis (cell
// side ≥ 2: 10 positions span ≤ 6 cells).
constexpr int kLeafCells = 6;

// The integral of the trilinear tent (1 − |x|) up to x.
double tentCdf(double x)
{
    if (x <= -1.0) return 0.0;
    if (x <= 0.0) return 0.5 * (x + 1.0) * (x + 1.0);
    if (x <= 1.0) return 1.0 - 0.5 * (1.0 - x) * (1.0 - x);
    return 1.0;
}

// Per lattice cell: the density mass (Σ ρ over its voxels) and the majorant (the largest
// value within a voxel of it: a trilinear sample there mixes only those). The leaves are
// spread over the threads; the mass is summed in fixed point (kMassFixed) and the majorant
// by an atomic maximum, both independent of the order the leaves come in.
class MassPass {
public:
    explicit MassPass(const ScatterLattice& L) : mL(L)
    {
        const size_t nCells = size_t(L.nb[0]) * size_t(L.nb[1]) * size_t(L.nb[2]) * 64;
        massFx.assign(nCells, 0);
        maj.assign(nCells, 0.f);
    }
    std::vector<int64_t> massFx;
    std::vector<float> maj;

    // Voxels lo..hi−1 of value v (a tile): the majorant over the positions (lo − 1, hi),
    // and with addMass v times its voxels in each cell.
    void addBox(const int64_t lo[3], const int64_t hi[3], float v, bool addMass)
    {
        int c0[3], c1[3];
        for (int a = 0; a < 3; ++a) {
            c0[a] = mL.cellOf(double(lo[a] - 1), a);
            c1[a] = mL.cellOf(double(hi[a]), a);
        }
        for (int x = c0[0]; x <= c1[0]; ++x)
            for (int y = c0[1]; y <= c1[1]; ++y)
                for (int z = c0[2]; z <= c1[2]; ++z) raiseMaj(mL.slotIndex(x, y, z), v);
        if (!addMass) return;
        const double cell = mL.cell;
        for (int x = c0[0]; x <= c1[0]; ++x)
            for (int y = c0[1]; y <= c1[1]; ++y)
                for (int z = c0[2]; z <= c1[2]; ++z) {
                    const int c[3] = {x, y, z};
                    double n = 1.0;
                    for (int a = 0; a < 3; ++a) {
                        const double cl = mL.origin[a] + c[a] * cell, ch = cl + cell;
                        // voxels i with i in [lo, hi) and cell of i = c: i in [ceil(cl), ceil(ch))
                        const double i0 = std::max(double(lo[a]), std::ceil(cl)), i1 = std::min(double(hi[a]), std::ceil(ch));
                        n *= std::max(0.0, i1 - i0);
                    }
                    addMassFx(mL.slotIndex(x, y, z), double(v) * n);
                }
    }

    // A voxel's mass goes where its trilinear support is: the tent function over
    // (i − 1, i + 1) per axis, integrated over each cell it overlaps (cell side ≥ 2: at most
    // two per axis). Counting it whole in the cell of its centre would misplace half a voxel
    // of mass at every face of a cloud and bias the fluence there by up to half a voxel / cell.
    // A leaf's share is summed in a local box first, then added.
    void addLeaf(const int32_t o[3], const FogTree::Leaf& leaf)
    {
        int base[3], nLoc[3], off[3][kDim], nc[3][kDim];
        double wgt[3][kDim][3];
        for (int a = 0; a < 3; ++a) tentWeights(o, a, base[a], nLoc[a], off[a], nc[a], wgt[a]);
        double local[kLeafCells][kLeafCells][kLeafCells] = {};
        float vmax = 0.f;
        for (uint32_t n = 0; n < LeafLevel::kCount; ++n) {
            const float v = leaf.values[n];
            if (!(v > 0.f)) continue;
            vmax = std::max(vmax, v);
            const int lx = int(LeafLevel::localX(n)), ly = int(LeafLevel::localY(n)), lz = int(LeafLevel::localZ(n));
            for (int i = 0; i < nc[0][lx]; ++i) {
                const double wx = double(v) * wgt[0][lx][i];
                for (int j = 0; j < nc[1][ly]; ++j) {
                    const double wxy = wx * wgt[1][ly][j];
                    for (int k = 0; k < nc[2][lz]; ++k) local[off[0][lx] + i][off[1][ly] + j][off[2][lz] + k] += wxy * wgt[2][lz][k];
                }
            }
        }
        if (!(vmax > 0.f)) return;
        for (int i = 0; i < nLoc[0]; ++i)
            for (int j = 0; j < nLoc[1]; ++j)
                for (int k = 0; k < nLoc[2]; ++k) addMassFx(mL.slotIndex(base[0] + i, base[1] + j, base[2] + k), local[i][j][k]);
        const int64_t lo[3] = {o[0], o[1], o[2]};
        const int64_t hi[3] = {lo[0] + kDim, lo[1] + kDim, lo[2] + kDim};
        addBox(lo, hi, vmax, false);
    }

private:
    const ScatterLattice& mL;

    void raiseMaj(size_t c, float v)
    {
        // Positive floats order like their bit patterns.
        uint32_t bits;
        std::memcpy(&bits, &v, 4);
        uint32_t* m = reinterpret_cast<uint32_t*>(&maj[c]);
        uint32_t cur = __atomic_load_n(m, __ATOMIC_RELAXED);
        while (cur < bits && !__atomic_compare_exchange_n(m, &cur, bits, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED)) {}
    }
    void addMassFx(size_t c, double v)
    {
        if (v == 0.0) return;
        __atomic_fetch_add(&massFx[c], int64_t(std::llround(v * kMassFixed)), __ATOMIC_RELAXED);
    }
    // Along axis a of the leaf at o: the first cell its tents reach (base), how many (nLoc),
    // and per voxel the first cell (off, from base), the count (nc) and the tent's share (wgt).
    void tentWeights(const int32_t o[3], int a, int& base, int& nLoc, int off[kDim], int nc[kDim], double wgt[kDim][3]) const
    {
        base = mL.cellOf(double(o[a]) - 1.0, a);
        nLoc = mL.cellOf(double(o[a] + kDim), a) - base + 1;
        for (int i = 0; i < kDim; ++i) {
            const double vx = double(o[a] + i);
            const int c0 = mL.cellOf(vx - 1.0, a), c1 = mL.cellOf(vx + 1.0, a);
            off[i] = c0 - base;
            nc[i] = std::min(3, c1 - c0 + 1);
            for (int k = 0; k < nc[i]; ++k) {
                const int c = c0 + k;
                // The lattice's first and last cells take what lies beyond them (none does:
                // the lattice has two voxels of margin).
                const double lo = c == 0 ? -1e300 : mL.origin[a] + c * mL.cell, hi = c == mL.n[a] - 1 ? 1e300 : mL.origin[a] + (c + 1) * mL.cell;
                wgt[i][k] = tentCdf(hi - vx) - tentCdf(lo - vx);
            }
        }
    }
};

struct LeafRef {
    int32_t o[3];
    int32_t leaf;
};

// The tiles of the tree added at once (few), its leaves listed for the threads.
std::vector<LeafRef> addTilesListLeaves(const FogTree& tree, MassPass& pass)
{
    std::vector<LeafRef> leafRefs;
    leafRefs.reserve(tree.leafCount);
    for (const FogTree::RootEntry& e : tree.root) {
        if (e.upper < 0) {
            if (e.value > 0.f) {
                const int64_t lo[3] = {e.x, e.y, e.z}, hi[3] = {e.x + UpperLevel::kWidth, e.y + UpperLevel::kWidth, e.z + UpperLevel::kWidth};
                pass.addBox(lo, hi, e.value, true);
            }
            continue;
        }
        const FogTree::Upper& up = tree.uppers[size_t(e.upper)];
        const int32_t uo[3] = {e.x, e.y, e.z};
        for (uint32_t a = 0; a < UpperLevel::kCount; ++a) {
            int32_t lo3[3];
            UpperLevel::coordOf(uo, a, lo3);
            if (up.child[a] < 0) {
                if (up.tile[a] > 0.f) {
                    const int64_t lo[3] = {lo3[0], lo3[1], lo3[2]};
                    const int64_t hi[3] = {lo[0] + UpperLevel::kChildWidth, lo[1] + UpperLevel::kChildWidth, lo[2] + UpperLevel::kChildWidth};
                    pass.addBox(lo, hi, up.tile[a], true);
                }
                continue;
            }
            const FogTree::Lower& low = tree.lowers[size_t(up.child[a])];
            for (uint32_t b = 0; b < LowerLevel::kCount; ++b) {
                int32_t o[3];
                LowerLevel::coordOf(lo3, b, o);
                const int32_t li = low.child[b];
                if (li < 0) {
                    if (low.tile[b] > 0.f) {
                        const int64_t lo[3] = {o[0], o[1], o[2]};
                        const int64_t hi[3] = {lo[0] + LeafLevel::kDim, lo[1] + LeafLevel::kDim, lo[2] + LeafLevel::kDim};
                        pass.addBox(lo, hi, low.tile[b], true);
                    }
                    continue;
                }
                leafRefs.push_back(LeafRef{{o[0], o[1], o[2]}, li});
            }
        }
    }
    return leafRefs;
}

// The slots, in the lattice's storage order (bricks of 4³ cells), and which bricks and
// super-bricks of 16³ cells hold any: a photon crosses an empty one in a single jump (the
// sky's photons cross a field's box mostly through empty air), and most of a field's air in
// jumps of 16 cells, not 4. Each brick keeps the cell box of its occupied cells (the photon
// sources).
void assignSlots(ScatterLattice& L, const MassPass& pass)
{
    const size_t nBricks = size_t(L.nb[0]) * size_t(L.nb[1]) * size_t(L.nb[2]);
    L.slot.assign(nBricks * 64, -1);
    L.brickFull.assign(nBricks, 0);
    L.superFull.assign(size_t(L.ns[0]) * size_t(L.ns[1]) * size_t(L.ns[2]), 0);
    L.brickBox.assign(nBricks, std::array<int, 6>{INT32_MAX, INT32_MAX, INT32_MAX, -1, -1, -1});
    for (size_t bi = 0; bi < nBricks; ++bi) {
        const int bx = int(bi / (size_t(L.nb[1]) * size_t(L.nb[2]))), by = int(bi / size_t(L.nb[2]) % size_t(L.nb[1])), bz = int(bi % size_t(L.nb[2]));
        for (int l = 0; l < 64; ++l) {
            const size_t c = bi * 64 + size_t(l);
            if (!(pass.maj[c] > 0.f)) continue;
            const int x = bx * 4 + (l >> 4), y = by * 4 + ((l >> 2) & 3), z = bz * 4 + (l & 3);
            L.slot[c] = int32_t(L.slotMaj.size());
            L.slotMaj.push_back(pass.maj[c]);
            L.slotMass.push_back(float(double(pass.massFx[c]) * (1.0 / kMassFixed)));
            L.brickFull[bi] = 1;
            L.superFull[L.superIndex(x, y, z)] = 1;
            std::array<int, 6>& bb = L.brickBox[bi];
            bb[0] = std::min(bb[0], x), bb[1] = std::min(bb[1], y), bb[2] = std::min(bb[2], z);
            bb[3] = std::max(bb[3], x), bb[4] = std::max(bb[4], y), bb[5] = std::max(bb[5], z);
        }
    }
}

} // namespace

ScatterLattice buildScatterLattice(const FogGridData& d, int threads)
{
    const FogTree& tree = d.tree;
    ScatterLattice L;
    double ext[3];
    for (int a = 0; a < 3; ++a) {
        L.origin[a] = double(d.nodeMin[a]) - 2.0;
        ext[a] = double(d.nodeMax[a] - d.nodeMin[a]) + 4.0;
    }
    const double leafVoxels = double(std::max<size_t>(1, tree.leafCount)) * double(LeafLevel::kCount);
    double cell = std::max(kMinCell, std::cbrt(leafVoxels / kTargetCells));
    cell = std::max(cell, std::cbrt(ext[0] * ext[1] * ext[2] / kMaxLatticeCells));
    L.cell = cell;
    L.invCell = 1.0 / cell;
    for (int a = 0; a < 3; ++a) L.n[a] = std::max(1, int(std::ceil(ext[a] * L.invCell)));
    for (int a = 0; a < 3; ++a) L.nb[a] = (L.n[a] + 3) / 4;
    for (int a = 0; a < 3; ++a) L.ns[a] = (L.n[a] + 15) / 16;

    MassPass pass(L);
    std::vector<LeafRef> leafRefs = addTilesListLeaves(tree, pass);
    tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<size_t>(0, leafRefs.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
            for (size_t k = r.begin(); k < r.end(); ++k) pass.addLeaf(leafRefs[k].o, tree.leaves[size_t(leafRefs[k].leaf)]);
        });
    });
    std::vector<LeafRef>().swap(leafRefs);
    assignSlots(L, pass);
    return L;
}

} // namespace cloudbake::render::scatter
