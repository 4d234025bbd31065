// cloudbake/bake/backend.h — what bakes and writes the grids of a `cloudbake` run.
//
// Two backends give the same files, byte for byte:
//   openvdbBackend()  OpenVDB's FloatGrid and cloudbake's OpenVDB-based writer (vdb_io.h):
//                     every input and output format; the library's runBakeJob(job) uses it;
//   leanBackend()     the LeafGrid (leaf_grid.h) and its writer (leaf_vdb.h), which need no
//                     libopenvdb at all: templates and scenes without meshes, written as .vdb.
// The `cloudbake` executable is built with the lean backend only, so that a bake does not pay
// for loading libopenvdb (tens of milliseconds of symbol binding at start-up, a third of a
// small bake); a run the lean backend cannot do (meshes, .nvdb, `plan`, `merge`, the OpenVDB
// writer asked for by CLOUDBAKE_VDB_WRITER=openvdb, an input that is not a regular file) is handed, before anything is printed or
// written, to `cloudbake-openvdb`, the same program built with the OpenVDB backend, which is
// installed beside it (execOpenVdbBuild).
// This header does not include OpenVDB.
#pragma once

#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/instance.h"
#include "cloudbake/bake/job.h"
#include "cloudbake/bake/vdb_io.h"

#include <stdexcept>
#include <string>
#include <vector>

namespace cloudbake::bake {

class GridBackend {
public:
    virtual ~GridBackend() = default;
    // "" when this backend can do `job`; else what it cannot do, for the message of
    // NeedsOpenVdb. Asked twice: before the input is read (`input` null: what the flags,
    // the environment and the input's kind of file decide) and after.
    virtual std::string unsupported(const BakeInput* input, const BakeJob& job) const = 0;
    // As bakeGrid (baker.h); the BakedGrid's `grid` is the backend's own.
    virtual BakedGrid bake(const DensityField& field, double voxelSize, Progress* progress, const SourceRef& densityRef,
                           const TileBox* tile) const = 0;
    // As writeGrid (vdb_io.h), for a grid of this backend's bake.
    virtual size_t write(const BakedGrid& grid, const GridMetadata& meta, const std::string& path, bool half,
                         const std::vector<std::string>& inputs) const = 0;
};

const GridBackend& openvdbBackend();
const GridBackend& leanBackend();

// Thrown by runBakeJob(job, backend) when the backend cannot do the run (its what(): why),
// before anything is printed, baked or written.
class NeedsOpenVdb : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

// runBakeJob (job.h) with the grids baked and written by `backend`.
int runBakeJob(const BakeJob& job, const GridBackend& backend);

// Replace this process by cloudbake-openvdb with the same arguments (`argv` as main got it):
// beside this executable (the build tree), else at its install place (libexec/cloudbake/).
// The environment gets CLOUDBAKE_EXECUTABLE, this executable's path, which `plan` writes into
// Slurm scripts. Returns only on failure: Error(ExitCode::Failure) naming where it looked.
[[noreturn]] void execOpenVdbBuild(char** argv, const std::string& why);

} // namespace cloudbake::bake
