// load(), bake() and the Grid they return: cloudbake::format's reader and cloudbake::bake's
// in-memory bake (in_memory.h), with progress reported and Ctrl-C checked on the calling
// (Python) thread while the bake runs on its own thread without the GIL.
#include "bindings.h"
#include "grid.h"

#include "cloudbake/bake/in_memory.h"
#include "cloudbake/error.h"
#include "cloudbake/format/dump.h"
#include "cloudbake/progress.h"

#include <pybind11/stl.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>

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

// How often the waiting thread reports progress and checks for signals: often enough that
// Ctrl-C feels immediate, rarely enough that the callback costs nothing next to the bake.
constexpr auto kPollInterval = std::chrono::milliseconds(50);

// A Python error saved while the bake winds down, raised again once it has.
struct SavedError {
    PyObject *type = nullptr, *value = nullptr, *trace = nullptr;
    bool set() const { return type != nullptr; }
    void fetch() { PyErr_Fetch(&type, &value, &trace); }
    [[noreturn]] void restore()
    {
        PyErr_Restore(type, value, trace);
        type = value = trace = nullptr;
        throw py::error_already_set();
    }
};

// The last bake's (leaves done, leaves in all): the tests check that an interrupted bake
// stopped before its end.
std::atomic<uint64_t> lastDone{0}, lastTotal{0};

py::object bakeEntry(const std::string& source, bool isText, std::optional<double> voxelSize, std::optional<int64_t> seed,
                     const std::string& frames, int threads, bool noVelocity, std::optional<int64_t> maxVoxels,
                     py::object progress)
{
    const bake::BakeInput input = readInput(source, isText);
    bake::MemoryBakeOptions options;
    options.voxelSize = voxelSize;
    options.seed = seed;
    options.frames = frames;
    options.threads = threads;
    options.noVelocity = noVelocity;
    if (maxVoxels) {
        // The flag's own range (bake/main.cpp): 1 to 2^50.
        if (*maxVoxels < 1 || *maxVoxels > (int64_t(1) << 50))
            throwUsage("max_voxels " + std::to_string(*maxVoxels) + ": expected 1 to 2^50");
        options.maxVoxels = uint64_t(*maxVoxels);
    }

    ProgressSink sink;
    std::vector<bake::BakedFrame> frameGrids;
    bool sequence = false;
    std::exception_ptr failure;
    std::mutex mutex;
    std::condition_variable finished;
    bool done = false;
    SavedError pyError;
    double reported = -1.0;
    {
        py::gil_scoped_release release;
        std::thread worker([&] {
            try {
                frameGrids = bake::bakeInMemory(input, options, &sink, &sequence);
            } catch (...) {
                failure = std::current_exception();
            }
            std::lock_guard<std::mutex> lock(mutex);
            done = true;
            finished.notify_all();
        });
        for (;;) {
            {
                std::unique_lock<std::mutex> lock(mutex);
                if (finished.wait_for(lock, kPollInterval, [&] { return done; })) break;
            }
            if (pyError.set()) continue;  // stopping: wait for the bake to unwind
            py::gil_scoped_acquire gil;
            // Signal handlers run only on the main thread, in PyErr_CheckSignals: Ctrl-C
            // raises KeyboardInterrupt here, and the bake stops at its next leaf.
            if (PyErr_CheckSignals() != 0) {
                pyError.fetch();
                sink.stop = true;
                continue;
            }
            const uint64_t total = sink.total.load();
            if (!progress.is_none() && total > 0) {
                const double fraction = std::min(1.0, double(sink.done.load()) / double(total));
                if (fraction != reported) {
                    reported = fraction;
                    if (!PyObject_CallFunction(progress.ptr(), "d", fraction)) {
                        pyError.fetch();
                        sink.stop = true;
                    }
                }
            }
        }
        worker.join();
        lastDone = sink.done.load();
        lastTotal = sink.total.load();
    }
    if (pyError.set()) pyError.restore();
    if (failure) std::rethrow_exception(failure);
    if (!progress.is_none()) progress(1.0);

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
          py::arg("threads"), py::arg("no_velocity"), py::arg("max_voxels"), py::arg("progress"),
          "bake a template or scene (a path, or JSON text): a Grid, or a list of Grids for a sequence");
}

} // namespace cloudbake::python
