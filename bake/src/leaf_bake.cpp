// The lean backend (backend.h): the bake into a LeafGrid, written by leaf_vdb; no OpenVDB.
#include "cloudbake/bake/backend.h"
#include "cloudbake/bake/leaf_grid.h"
#include "cloudbake/bake/leaf_vdb.h"
#include "leaf_tasks.h"

#include "cloudbake/progress.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <atomic>
#include <cstdlib>
#include <cstring>
#include <memory>

#include <sys/stat.h>

namespace cloudbake::bake {
namespace {

// The same leaves, values and masks as the OpenVDB bake (baker_openvdb.cpp), each non-empty
// leaf written straight into the grid's mapping (no allocation per leaf), then sorted into
// tree order: the LeafGrid is the same for any thread count.
BakedGrid bakeLeaves(const DensityField& field, double voxelSize, Progress* progress, const SourceRef& densityRef,
                     const TileBox* tile)
{
    const std::vector<LeafTask> tasks = listLeaves(field, voxelSize, tile);
    auto grid = std::make_shared<LeafGrid>(tasks.size(), voxelSize);
    std::atomic<bool> nonFinite{false};
    std::atomic<uint64_t> noisePoints{0};
    tbb::parallel_for(tbb::blocked_range<size_t>(0, tasks.size(), 1), [&](const tbb::blocked_range<size_t>& range) {
        uint64_t evaluated = 0;
        LeafData scratch;
        for (size_t t = range.begin(); t != range.end(); ++t) {
            const LeafTask& task = tasks[t];
            const LeafValues r = evaluateLeaf(field, task, voxelSize, scratch.values, scratch.mask);
            evaluated += r.evaluated;
            if (r.nonFinite) nonFinite = true;
            if (r.active > 0) {
                LeafData& leaf = grid->add();
                std::memcpy(leaf.mask, scratch.mask, sizeof leaf.mask);
                std::memcpy(leaf.values, scratch.values, sizeof leaf.values);
                for (int k = 0; k < 3; ++k) leaf.origin[k] = task.origin[size_t(k)];
            }
            if (progress) progress->advance();
        }
        noisePoints += evaluated;
    });
    if (nonFinite)
        densityRef.fail("the density is not finite somewhere in the cloud (NaN or Inf); expected a smaller density_scale");
    grid->sortTreeOrder();

    const LeafGridStats stats = leafGridStats(*grid);
    BakedGrid out;
    out.leafCount = grid->size();
    out.activeVoxels = stats.activeVoxels;
    if (stats.activeVoxels > 0)
        for (size_t k = 0; k < 3; ++k) {
            out.activeMin[k] = stats.bboxMin[k];
            out.activeMax[k] = stats.bboxMax[k];
        }
    out.voxelSize = voxelSize;
    out.noisePoints = noisePoints;
    out.inCoreBytes = stats.memUsage;
    out.candidateLeaves = tasks.size();
    out.grid = grid;
    return out;
}

bool hasMeshes(const BakeInput& input)
{
    if (input.kind == InputKind::Template) return !input.tmpl.meshes.empty();
    for (const format::Template& t : input.templates)
        if (!t.meshes.empty()) return true;
    return false;
}

class LeanBackend final : public GridBackend {
public:
    std::string unsupported(const BakeInput* input, const BakeJob& job) const override
    {
        if (!input) {
            // By its name alone: a name of no format is job.cpp's error, in its place.
            const std::string nvdb = ".nvdb";
            if (job.output.size() >= nvdb.size() && job.output.compare(job.output.size() - nvdb.size(), nvdb.size(), nvdb) == 0)
                return "NanoVDB output";
            if (const char* w = std::getenv("CLOUDBAKE_VDB_WRITER"); w && std::strcmp(w, "openvdb") == 0)
                return "CLOUDBAKE_VDB_WRITER=openvdb";
            // A pipe or a device can be read once: if the input then turned out to need
            // cloudbake-openvdb, it could not read it again. A missing file is the input
            // reader's error, in its place.
            struct stat st;
            if (::stat(job.input.c_str(), &st) == 0 && !S_ISREG(st.st_mode)) return "an input that is not a regular file";
            return "";
        }
        if (hasMeshes(*input)) return "meshes (OpenVDB's meshToVolume)";
        return "";
    }
    BakedGrid bake(const DensityField& field, double voxelSize, Progress* progress, const SourceRef& densityRef,
                   const TileBox* tile) const override
    {
        return bakeLeaves(field, voxelSize, progress, densityRef, tile);
    }
    size_t write(const BakedGrid& grid, const GridMetadata& meta, const std::string& path, bool half,
                 const std::vector<std::string>& inputs) const override
    {
        return writeLeafGrid(*std::static_pointer_cast<const LeafGrid>(grid.grid), meta, path, half, inputs);
    }
};

} // namespace

const GridBackend& leanBackend()
{
    static const LeanBackend backend;
    return backend;
}

} // namespace cloudbake::bake
