// A bake cut into tiles: the layout, the cost of each tile, the bake's identity (see tiles.h).
#include "tiles/tiles.h"

#include "cloudbake/format/mesh.h"

#include "cloudbake/error.h"
#include "cloudbake/format/dump.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>

namespace cloudbake::bake {
namespace {

int64_t floorDiv(int64_t a, int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); }

// What a task costs beyond its grid, and per estimated active voxel (the estimate, the
// ellipsoids' volume, is an upper bound of the active voxels: 1.8x them on the congestus).
// Measured here with /usr/bin/time -v beside `cloudbake plan` on examples/field_congestus.json
// at 6 m (72.2 M estimated, 39.1 M active: 3.25 s CPU, 285 MB peak, 134.8 MiB file) and
// cumulus_congestus.json at 3 m (124 M, 67.3 M: 5.5 s, 402 MB, 224 MiB), --threads 1.
constexpr double kProcessBytes = 48.0 * 1048576.0;  // resident size before the grid (33 MiB measured), with room
constexpr double kBytesPerVoxel = 3.6;              // peak resident bytes per estimated active voxel (leaves, tasks, write buffer)
constexpr double kCpuSecondsPerVoxel = 45e-9;       // bake + Blosc write, per estimated active voxel
constexpr double kCpuSecondsPerCandidate = 2e-9;    // leaf setup and ellipsoid tests, per candidate voxel
constexpr double kFileBytesPerVoxel = 2.0;          // Blosc'd floats and masks, per estimated active voxel
constexpr double kFileBytesPerVoxelHalf = 1.2;

std::string worldText(int64_t v, bool lo, double voxelSize)
{
    if (v == (lo ? -kUnbounded : kUnbounded)) return lo ? "-inf" : "+inf";
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", double(v) * voxelSize);
    return buf;
}

// Cut `weights` (one per block, in order) into `parts` runs of at least one block each, the
// running sum at each cut as close as it can be to k/parts of the total (a small uniform
// weight added, so empty stretches are shared out evenly). Returns parts − 1 cut positions
// (block offsets 1 .. n − 1), ascending.
std::vector<int64_t> balancedCuts(const std::vector<double>& weights, int parts)
{
    const size_t n = weights.size();
    double total = 0;
    for (double w : weights) total += w;
    const double even = total > 0 ? 1e-6 * total / double(n) : 1.0;
    std::vector<double> prefix(n + 1, 0.0);
    for (size_t i = 0; i < n; ++i) prefix[i + 1] = prefix[i] + weights[i] + even;
    std::vector<int64_t> cuts;
    size_t prev = 0;
    for (int k = 1; k < parts; ++k) {
        const double target = prefix[n] * double(k) / double(parts);
        const size_t lo = prev + 1, hi = n - size_t(parts - k);
        size_t best = lo;
        for (size_t c = lo; c <= hi; ++c)
            if (std::fabs(prefix[c] - target) < std::fabs(prefix[best] - target)) best = c;
        cuts.push_back(int64_t(best));
        prev = best;
    }
    return cuts;
}

} // namespace

TileSpec parseTileSpec(const std::string& text, const std::string& flag)
{
    const std::string expected = "expected I/N: tile I of N, whole numbers with 1 <= I <= N <= " + std::to_string(kMaxTiles) +
                                 " (e.g. " + flag + " 3/8)";
    const auto slash = text.find('/');
    auto number = [&](const std::string& s, int& out) {
        if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos) return false;
        out = std::stoi(s);
        return true;
    };
    TileSpec t;
    if (slash == std::string::npos || !number(text.substr(0, slash), t.index) || !number(text.substr(slash + 1), t.count))
        throwUsage(flag + " " + text + ": " + expected);
    if (t.count < 1 || t.count > kMaxTiles)
        throwUsage(flag + " " + text + ": found " + std::to_string(t.count) + " tiles, " + expected);
    if (t.index < 1 || t.index > t.count)
        throwUsage(flag + " " + text + ": found tile " + std::to_string(t.index) + " of " + std::to_string(t.count) +
                   ", " + expected);
    return t;
}

TileBox TileLayout::box(int index) const
{
    const int i = index - 1, ix = i / nz, iz = i % nz;
    TileBox b;
    b.lo[0] = ix == 0 ? -kUnbounded : xCuts[size_t(ix - 1)];
    b.hi[0] = ix == nx - 1 ? kUnbounded : xCuts[size_t(ix)];
    const std::vector<int64_t>& zc = zCuts[size_t(ix)];
    b.lo[1] = iz == 0 ? -kUnbounded : zc[size_t(iz - 1)];
    b.hi[1] = iz == nz - 1 ? kUnbounded : zc[size_t(iz)];
    return b;
}

std::string TileLayout::describe(int index, double voxelSize) const
{
    const TileBox b = box(index);
    return "x [" + worldText(b.lo[0], true, voxelSize) + ", " + worldText(b.hi[0], false, voxelSize) + ") z [" +
           worldText(b.lo[1], true, voxelSize) + ", " + worldText(b.hi[1], false, voxelSize) + ")";
}

std::string TileLayout::text() const
{
    std::string s = std::to_string(count) + " " + std::to_string(nx) + "x" + std::to_string(nz) + " block " +
                    std::to_string(block) + " x";
    for (size_t i = 0; i < xCuts.size(); ++i) s += (i ? "," : " ") + std::to_string(xCuts[i]);
    s += " z";
    for (size_t i = 0; i < zCuts.size(); ++i) {
        s += i ? "|" : " ";
        for (size_t j = 0; j < zCuts[i].size(); ++j) s += (j ? "," : "") + std::to_string(zCuts[i][j]);
    }
    return s;
}

TileLayout layoutTiles(const DensityField& field, double voxelSize, int count, const std::string& flag)
{
    TileLayout L;
    L.count = count;
    L.zCuts.assign(1, {});
    if (count == 1 || field.ellipsoids().empty()) {
        if (count != 1)
            throwUsage(flag + ": the scene has no cloud to cut into " + std::to_string(count) + " tiles");
        return L;
    }
    const BakeEstimate whole = estimateBake(field, voxelSize);
    // One block size: the pair nx × nz = count that fits the scene's blocks with the squarest
    // tiles, its balanced cuts, and the imbalance (the largest tile's estimate over the mean).
    struct Attempt {
        TileLayout layout;
        double imbalance = 0;
        bool fits = false;
        int64_t nbx = 0, nbz = 0;
    };
    auto attempt = [&](int64_t block) {
        Attempt A;
        const int64_t bx0 = floorDiv(whole.indexMin[0], block), bx1 = floorDiv(whole.indexMax[0], block);
        const int64_t bz0 = floorDiv(whole.indexMin[2], block), bz1 = floorDiv(whole.indexMax[2], block);
        const int64_t nbx = bx1 - bx0 + 1, nbz = bz1 - bz0 + 1;
        A.nbx = nbx, A.nbz = nbz;
        int bestX = 0;
        double bestRatio = 0;
        for (int nx = 1; nx <= count; ++nx) {
            if (count % nx) continue;
            const int nz = count / nx;
            if (nx > nbx || nz > nbz) continue;
            const double ratio = std::fabs(std::log((double(nbx) / nx) / (double(nbz) / nz)));
            if (!bestX || ratio < bestRatio) bestX = nx, bestRatio = ratio;
        }
        if (!bestX) return A;
        A.fits = true;
        TileLayout& L = A.layout;
        L.count = count;
        L.block = block;
        L.nx = bestX;
        L.nz = count / bestX;
        // The estimated active voxels of each block column (x, z), from each ellipsoid's footprint.
        std::vector<double> columns(size_t(nbx * nbz), 0.0);
        double total = 0;
        for (const FieldEllipsoid& e : field.ellipsoids())
            for (const auto& smp : footprintSamples(e, voxelSize)) {
                const int64_t cx = std::clamp(floorDiv(std::llround(smp[0] / voxelSize), block) - bx0, int64_t(0), nbx - 1);
                const int64_t cz = std::clamp(floorDiv(std::llround(smp[1] / voxelSize), block) - bz0, int64_t(0), nbz - 1);
                columns[size_t(cx * nbz + cz)] += smp[2];
                total += smp[2];
            }
        // x into nx slabs, then each slab along z into nz tiles, each balanced by those weights.
        std::vector<double> xs(size_t(nbx), 0.0);
        for (int64_t x = 0; x < nbx; ++x)
            for (int64_t z = 0; z < nbz; ++z) xs[size_t(x)] += columns[size_t(x * nbz + z)];
        const std::vector<int64_t> xc = balancedCuts(xs, L.nx);
        for (int64_t c : xc) L.xCuts.push_back((bx0 + c) * block);
        L.zCuts.assign(size_t(L.nx), {});
        double largest = 0;
        for (int ix = 0; ix < L.nx; ++ix) {
            const int64_t from = ix == 0 ? 0 : xc[size_t(ix - 1)], to = ix == L.nx - 1 ? nbx : xc[size_t(ix)];
            std::vector<double> zs(size_t(nbz), 0.0);
            for (int64_t x = from; x < to; ++x)
                for (int64_t z = 0; z < nbz; ++z) zs[size_t(z)] += columns[size_t(x * nbz + z)];
            const std::vector<int64_t> zc = balancedCuts(zs, L.nz);
            for (int64_t c : zc) L.zCuts[size_t(ix)].push_back((bz0 + c) * block);
            for (int iz = 0; iz < L.nz; ++iz) {
                const int64_t zf = iz == 0 ? 0 : zc[size_t(iz - 1)], zt = iz == L.nz - 1 ? nbz : zc[size_t(iz)];
                double w = 0;
                for (int64_t z = zf; z < zt; ++z) w += zs[size_t(z)];
                largest = std::max(largest, w);
            }
        }
        A.imbalance = total > 0 ? largest / (total / count) : 1.0;
        return A;
    };
    // The largest block (128 voxels, halved down to one leaf) whose tiles are within 25 % of
    // an even share; when none is, the most even one (coarse blocks on a small scene can leave
    // one tile twice the others').
    constexpr double kEvenEnough = 1.25;
    Attempt best, smallest;
    for (int64_t block = kTileBlockMax; block >= kTileBlockMin; block /= 2) {
        Attempt A = attempt(block);
        smallest = A;
        if (!A.fits) continue;
        if (A.imbalance <= kEvenEnough) return A.layout;
        if (!best.fits || A.imbalance < best.imbalance) best = std::move(A);
    }
    if (best.fits) return best.layout;
    throwUsage(flag + ": the scene is " + std::to_string(smallest.nbx) + " x " + std::to_string(smallest.nbz) +
               " leaves (8 voxels) across in x and z, too small for " + std::to_string(count) + " tiles (nx x nz = " +
               std::to_string(count) + " with nx <= " + std::to_string(smallest.nbx) + " and nz <= " +
               std::to_string(smallest.nbz) + "); use fewer tiles or a smaller --voxel-size");
}

TileCost estimateTileCost(const DensityField& field, double voxelSize, const TileBox* box, bool half)
{
    TileCost c;
    c.estimate = estimateBake(field, voxelSize, box);
    c.memoryBytes = kProcessBytes + std::max(bakeMemoryBytes(c.estimate), c.estimate.activeVoxels * kBytesPerVoxel);
    c.cpuSeconds = c.estimate.activeVoxels * kCpuSecondsPerVoxel + c.estimate.candidateVoxels * kCpuSecondsPerCandidate;
    c.fileBytes = 4096.0 + c.estimate.activeVoxels * (half ? kFileBytesPerVoxelHalf : kFileBytesPerVoxel);
    return c;
}

std::string bakeIdentity(const BakeInput& input, std::optional<int64_t> seed, double voxelSize, bool half)
{
    std::string text = std::string("cloudbake ") + CLOUDBAKE_VERSION + "\n";
    text += input.kind == InputKind::Template ? format::toJson(input.tmpl) : format::toJson(input.scene);
    for (const Template& t : input.templates) text += "\n" + format::toJson(t);
    // Mesh files are not in the JSON: their bytes' hashes are.
    const auto meshHashes = [&](const Template& t) {
        for (const format::MeshShape& m : t.meshes) {
            char h[40];
            std::snprintf(h, sizeof h, "\nmesh %016llx", (unsigned long long)(m.geometry ? m.geometry->hash : 0));
            text += h;
        }
    };
    if (input.kind == InputKind::Template) meshHashes(input.tmpl);
    for (const Template& t : input.templates) meshHashes(t);
    char buf[96];
    std::snprintf(buf, sizeof buf, "\nseed %lld voxel %.17g half %d", seed ? (long long)*seed : -1LL, voxelSize, half ? 1 : 0);
    text += buf;
    // FNV-1a, 64 bit.
    uint64_t h = 0xcbf29ce484222325ULL;
    for (unsigned char ch : text) h = (h ^ ch) * 0x100000001b3ULL;
    std::snprintf(buf, sizeof buf, "%016llx", (unsigned long long)h);
    return buf;
}

} // namespace cloudbake::bake
