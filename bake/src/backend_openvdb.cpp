// The OpenVDB backend (backend.h): bakeGrid's FloatGrid, written by vdb_io (every format).
#include "cloudbake/bake/backend.h"

namespace cloudbake::bake {
namespace {

class OpenVdbBackend final : public GridBackend {
public:
    std::string unsupported(const BakeInput*, const BakeJob&) const override { return ""; }
    BakedGrid bake(const DensityField& field, double voxelSize, Progress* progress, const SourceRef& densityRef,
                   const TileBox* tile) const override
    {
        return bakeGrid(field, voxelSize, progress, densityRef, tile);
    }
    size_t write(const BakedGrid& grid, const GridMetadata& meta, const std::string& path, bool half,
                 const std::vector<std::string>& inputs) const override
    {
        return writeGrid(grid, meta, path, half, inputs);
    }
};

} // namespace

const GridBackend& openvdbBackend()
{
    static const OpenVdbBackend backend;
    return backend;
}

int runBakeJob(const BakeJob& job) { return runBakeJob(job, openvdbBackend()); }

} // namespace cloudbake::bake
