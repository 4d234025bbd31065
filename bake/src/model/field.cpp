// Fields of clouds: seeded dart throwing in the x/z rectangle.
#include "model/field.h"

#include "cloudbake/rng.h"
#include "cloudbake/strings.h"

#include <array>

namespace cloudbake::bake {

std::vector<FieldCloud> placeField(const format::FieldSpec& f, uint64_t seedOffset,
                                   std::vector<std::array<double, 2>>& placed)
{
    std::vector<FieldCloud> out;
    Rng rng(mixSeeds(uint64_t(f.seed) + seedOffset, 0x6669656c64ULL /* "field" */));
    const double spacing2 = f.min_spacing * f.min_spacing;
    const int64_t budget = 200 * f.count + 1000;  // attempts before giving up
    for (int64_t attempt = 0; attempt < budget && int64_t(out.size()) < f.count; ++attempt) {
        const double x = rng.uniform(f.areaMin[0], f.areaMax[0]);
        const double z = rng.uniform(f.areaMin[1], f.areaMax[1]);
        const double scale = f.scaleLo == f.scaleHi ? f.scaleLo : rng.uniform(f.scaleLo, f.scaleHi);
        const double rot = rng.uniform(0.0, 360.0);
        const uint64_t seed = rng.next();
        bool ok = true;
        for (const auto& q : placed) {
            const double dx = q[0] - x, dz = q[1] - z;
            if (dx * dx + dz * dz < spacing2) {
                ok = false;
                break;
            }
        }
        if (!ok) continue;
        placed.push_back({x, z});
        out.push_back({{x, f.altitude, z}, scale, rot, seed});
    }
    if (int64_t(out.size()) < f.count)
        f.countRef.fail("placed only " + std::to_string(out.size()) + " of " + std::to_string(f.count) + " clouds at least " +
                        formatNumber(f.min_spacing) +
                        " apart in the area; expected a larger area, a smaller min_spacing or a smaller count");
    return out;
}

} // namespace cloudbake::bake
