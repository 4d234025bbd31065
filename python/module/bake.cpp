// load(), bake() and the Grid they return: cloudbake::format's reader and cloudbake::bake's
// in-memory bake (in_memory.h), with progress reported and Ctrl-C checked on the calling
// (Python) thread while the bake runs on its own thread without the GIL.
#include "bindings.h"
#include "grid.h"
#include "watch.h"

#include "cloudbake/bake/in_memory.h"
#include "cloudbake/error.h"
#include "cloudbake/format/dump.h"
#include "cloudbake/progress.h"

#include <pybind11/stl.h>

#include <atomic>

namespace py = pybind11;

namespace cloudbake::python {
namespace {

// The name a dict's JSON text is parsed under: the package strips it (and the line and
// column in that text, which the caller never saw) from error messages.
constexpr const char* kDictName = "<dict>";

bake::BakeInput readInput(const std::string& source, bool isText)
{
    return isText ? bake::parseInput(source, kDictName) : bake::loadInput(source);
}

// The last bake's (leaves done, leaves in all): the tests check that an interrupted bake
// stopped before its end.
std::atomic<uint64_t> lastDone{0}, lastTotal{0};

py::object bakeEntry(const std::string& source, bool isText, std::optional<double> voxelSize, std::optional<int64_t> seed,
                     const std::string& frames, int threads, bool noVelocity, std::optional<int64_t> maxVoxels,
                     int lod, py::object progress)
{
    const bake::BakeInput input = readInput(source, isText);
    bake::MemoryBakeOptions options;
    options.voxelSize = voxelSize;
    options.seed = seed;
    options.frames = frames;
    options.threads = threads;
    options.noVelocity = noVelocity;
    options.lod = lod;
    if (maxVoxels) {
        // The flag's own range (bake/main.cpp): 1 to 2^50.
        if (*maxVoxels < 1 || *maxVoxels > (int64_t(1) << 50))
            throwUsage("max_voxels " + std::to_string(*maxVoxels) + ": expected 1 to 2^50");
        options.maxVoxels = uint64_t(*maxVoxels);
    }

    ProgressSink sink;
    std::vector<bake::BakedFrame> frameGrids;
    bool sequence = false;
    {
        struct Record {  // the work done, finished or not
            ProgressSink& sink;
            ~Record()
            {
                lastDone = sink.done.load();
                lastTotal = sink.total.load();
            }
        } record{sink};
        runWatched([&] { frameGrids = bake::bakeInMemory(input, options, &sink, &sequence); }, sink, progress);
    }

    std::vector<Grid> grids;
    for (bake::BakedFrame& f : frameGrids) grids.emplace_back(std::make_shared<const bake::BakedFrame>(std::move(f)));
    if (sequence) return py::cast(std::move(grids));
    return py::cast(grids.at(0));
}

} // namespace

void registerBake(py::module_& m)
{
    registerGrid(m);
    m.def(
        "load",
        [](const std::string& source, bool isText) {
            const bake::BakeInput input = readInput(source, isText);
            return std::make_pair(std::string(input.kindName()),
                                  input.kind == bake::InputKind::Template ? format::toJson(input.tmpl) : format::toJson(input.scene));
        },
        py::arg("source"), py::arg("is_text"),
        "(kind, JSON text) of a template or scene as --print-input prints it: a path, or JSON text (is_text)");
    m.def("_last_bake_work", [] { return std::make_pair(lastDone.load(), lastTotal.load()); },
          "(leaves baked, leaves in all) of the last bake, for tests of interruption");
    m.def("bake", &bakeEntry, py::arg("source"), py::arg("is_text"), py::arg("voxel_size"), py::arg("seed"), py::arg("frames"),
          py::arg("threads"), py::arg("no_velocity"), py::arg("max_voxels"), py::arg("lod"), py::arg("progress"),
          "bake a template or scene (a path, or JSON text): a Grid, or a list of Grids for a sequence");
}

} // namespace cloudbake::python
