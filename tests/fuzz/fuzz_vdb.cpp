// libFuzzer target: the renderer's VDB and NanoVDB readers, cloudbake::render::loadFogGrid,
// on arbitrary bytes, opened once from memory (vdb::GridFile's in-memory constructor: the
// same archive reading and decoding as a path, without the file; the format is told by the
// magic number). The corpus holds .nvdb seeds (zip, blosc, Fp16+zip from nanovdb_convert):
// an uncompressed NanoVDB grid has a 270 kB upper node, past -max_len, so the grid-buffer
// walk is mutated through real files by tests/robustness/test_vdb_input.py, which also
// covers reading from a path.
//
// Properties, beyond "does not crash, hang, leak or allocate without bound" (the run's
// -rss_limit_mb / -malloc_limit_mb / -timeout catch the last three):
//  - the only exceptions are cloudbake::Error with ExitCode::Input (exit 3) or
//    ExitCode::Limit (exit 4), and the message names the input (its name stands for the path);
//  - an opened file's grids can be described, and a loaded grid is one of them;
//  - an accepted grid has a finite, non-degenerate transform, an index box inside the
//    documented limits, a finite maximum value, and round-trips index → world → index.
#include "cloudbake/error.h"
#include "cloudbake/render/grid_io.h"
#include "cloudbake/vdb/reader.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>

namespace {

const std::string gPath = "fuzz_vdb.input";  // the name messages must carry

[[noreturn]] void violated(const char* what, const std::string& detail)
{
    std::fprintf(stderr, "fuzz_vdb: property violated: %s: %s\n", what, detail.c_str());
    std::abort();
}

void checkError(const cloudbake::Error& e, const char* where)
{
    const std::string m = e.what();
    if (e.code() != cloudbake::ExitCode::Input && e.code() != cloudbake::ExitCode::Limit)
        violated(where, "exit code " + std::to_string(int(e.code())) + ": " + m);
    if (m.find(gPath) == std::string::npos) violated("the message names the path", m);
}

bool finite(const cloudbake::Vec3& v)
{
    return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

} // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    using namespace cloudbake;
    using namespace cloudbake::render;
    std::optional<cloudbake::vdb::GridFile> file;
    try {
        file.emplace(gPath, data, size);
        (void)describeGrids(file->grids());
    } catch (const cloudbake::Error& e) {
        checkError(e, "opening errors are input (3) or limit (4) errors");
        return 0;
    }
    try {
        const FogGrid g = loadFogGrid(*file, "");
        if (file->grids().empty()) violated("a file that loads lists its grids", "");
        if (g.fileGrids().size() != file->grids().size()) violated("the loaded grid names the file's grids", "");
        if (g.path() != gPath) violated("the loaded grid names the input", g.path());
        if (!g.valid()) violated("loadFogGrid returns a valid grid", "");
        const Vec3 vs = g.voxelSize();
        if (!finite(vs) || !(vs[0] > 0) || !(vs[1] > 0) || !(vs[2] > 0)) violated("voxel size finite and > 0", "");
        if (!std::isfinite(g.maxValue())) violated("max value finite", std::to_string(g.maxValue()));
        if (!g.empty()) {
            const BBox3 ib = g.indexBBox();
            const BBox3 wb = g.worldBBox();
            if (!finite(ib.min) || !finite(ib.max) || !finite(wb.min) || !finite(wb.max))
                violated("bounding boxes finite", "");
            for (int i = 0; i < 3; ++i) {
                if (ib.max[i] - ib.min[i] + 1 > double(kMaxIndexExtent)) violated("index extent within limit", "");
                if (std::fabs(ib.min[i]) > double(kMaxIndexCoord) || std::fabs(ib.max[i]) > double(kMaxIndexCoord))
                    violated("index coordinates within limit", "");
            }
            // index → world → index round trip at the box's corners.
            for (const Vec3& p : {ib.min, ib.max}) {
                const Vec3 w = g.indexToWorld(p);
                const Vec3 q = g.worldToIndex(w);
                if (!finite(w) || !finite(q)) violated("transform finite", "");
                for (int i = 0; i < 3; ++i)
                    if (std::fabs(q[i] - p[i]) > 1e-3 * (1.0 + std::fabs(p[i])))
                        violated("index -> world -> index round trip", std::to_string(q[i] - p[i]));
            }
        }
    } catch (const cloudbake::Error& e) {
        checkError(e, "loadFogGrid errors are input (3) or limit (4) errors");
    }
    return 0;
}
