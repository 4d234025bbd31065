#include "image/dither.h"

#include "cloudbake/rng.h"

#include <array>
#include <cmath>
#include <vector>

namespace cloudbake::render {

namespace {

constexpr int kN = kDitherSide, kCount = kN * kN;

// Void-and-cluster (Ulichney 1993) on a kN×kN torus with a Gaussian filter (σ = 1.5).
// energy[p] = Σ over set pixels q of K(p − q); the tightest cluster is the set pixel with
// the largest energy, the largest void the empty pixel with the smallest. Ties go to the
// lowest index, so the pattern is the same on every machine.
class VoidAndCluster {
public:
    VoidAndCluster()
    {
        for (int dy = 0; dy < kN; ++dy)
            for (int dx = 0; dx < kN; ++dx) {
                const int ex = std::min(dx, kN - dx), ey = std::min(dy, kN - dy);
                mKernel[size_t(dy * kN + dx)] = float(std::exp(-(ex * ex + ey * ey) / (2.0 * 1.5 * 1.5)));
            }
    }

    std::vector<float> ranks()
    {
        // The initial pattern: a tenth of the pixels at random, then swapped (tightest
        // cluster to largest void) until it is homogeneous.
        std::vector<char> initial(kCount, 0);
        Rng rng(0x5eed'd17e'5eedULL);
        const int ones = kCount / 10;
        for (int placed = 0; placed < ones;) {
            const int p = int(rng.next() % uint64_t(kCount));
            if (!initial[size_t(p)]) initial[size_t(p)] = 1, ++placed;
        }
        load(initial);
        for (int guard = 0; guard < 4 * kCount; ++guard) {
            const int cluster = extreme(true);
            toggle(cluster);
            const int hole = extreme(false);
            toggle(hole);
            if (hole == cluster) break;
        }
        const std::vector<char> prototype = mSet;

        std::vector<int> rank(kCount, -1);
        // Phase 1: remove the initial pixels one by one, tightest cluster first: the last
        // removed gets rank 0.
        for (int r = ones - 1; r >= 0; --r) {
            const int c = extreme(true);
            toggle(c);
            rank[size_t(c)] = r;
        }
        // Phases 2 and 3: from the prototype, fill the largest void until every pixel is
        // set (with Σ K constant over the torus, the largest void of the set pixels is the
        // tightest cluster of the empty ones: Ulichney's phase 3).
        load(prototype);
        for (int r = ones; r < kCount; ++r) {
            const int v = extreme(false);
            toggle(v);
            rank[size_t(v)] = r;
        }
        std::vector<float> out(kCount);
        for (int i = 0; i < kCount; ++i) out[size_t(i)] = float((rank[size_t(i)] + 0.5) / kCount);
        return out;
    }

private:
    void load(const std::vector<char>& set)
    {
        mSet.assign(kCount, 0);
        mEnergy.assign(kCount, 0.f);
        for (int p = 0; p < kCount; ++p)
            if (set[size_t(p)]) toggle(p);
    }
    void toggle(int p)
    {
        const float sign = mSet[size_t(p)] ? -1.f : 1.f;
        mSet[size_t(p)] = !mSet[size_t(p)];
        const int px = p % kN, py = p / kN;
        for (int y = 0; y < kN; ++y) {
            const int dy = (y - py + kN) % kN;
            for (int x = 0; x < kN; ++x) mEnergy[size_t(y * kN + x)] += sign * mKernel[size_t(dy * kN + (x - px + kN) % kN)];
        }
    }
    // The set pixel of largest energy (cluster) or the empty pixel of smallest (void).
    int extreme(bool cluster) const
    {
        int best = -1;
        for (int p = 0; p < kCount; ++p) {
            if (bool(mSet[size_t(p)]) != cluster) continue;
            if (best < 0 || (cluster ? mEnergy[size_t(p)] > mEnergy[size_t(best)] : mEnergy[size_t(p)] < mEnergy[size_t(best)])) best = p;
        }
        return best;
    }

    std::array<float, kCount> mKernel{};
    std::vector<char> mSet;
    std::vector<float> mEnergy;
};

} // namespace

const float* blueNoiseThresholds()
{
    static const std::vector<float> table = VoidAndCluster().ranks();
    return table.data();
}

} // namespace cloudbake::render
