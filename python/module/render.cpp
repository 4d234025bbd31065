// render() and write_image(): cloudrender's run (render/job.h) with the image returned
// instead of written, watched as bake() is (watch.h: progress per tile, Ctrl-C), and
// cloudrender's PNG and EXR writers (image_io.h).
#include "bindings.h"
#include "watch.h"

#include "cloudbake/error.h"
#include "cloudbake/frames.h"
#include "cloudbake/progress.h"
#include "cloudbake/render/image.h"
#include "cloudbake/render/image_io.h"
#include "cloudbake/render/job.h"
#include "cloudbake/vdb/reader.h"

#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <array>
#include <atomic>
#include <cstring>
#include <optional>

namespace py = pybind11;

namespace cloudbake::python {
namespace {

// The options both programs share with cloudrender's flags (None: the flag not given).
struct RenderOptions {
    std::string scene;
    std::optional<std::pair<double, double>> res;
    std::string lighting;
    std::optional<int> samples;
    int threads = 0;
    bool transparent = false;
    std::optional<double> kappa;
    std::optional<std::array<double, 3>> camera, lookAt;
    std::optional<double> fov;
    std::optional<double> shutter, fps;  // --shutter, --fps
    double lodBias = 0.0;                // --lod-bias
    bool noLod = false;                  // --no-lod
    std::string output;                  // -o: written as cloudrender writes it, no array returned
};

std::optional<Vec3> vec3(const std::optional<std::array<double, 3>>& v)
{
    if (!v) return std::nullopt;
    return Vec3{(*v)[0], (*v)[1], (*v)[2]};
}

py::array_t<float> imageArray(const render::Image& img)
{
    py::array_t<float> out({size_t(img.height), size_t(img.width), size_t(4)});
    std::memcpy(out.mutable_data(), img.rgba.data(), img.rgba.size() * sizeof(float));
    return out;
}

// The last render's (tile passes done, in all): the tests check that an interrupted render
// stopped before its end.
std::atomic<uint64_t> lastDone{0}, lastTotal{0};

// Runs the watched render and records its work, finished or not.
void watchRender(const std::function<void()>& work, ProgressSink& sink, const py::object& progress)
{
    struct Record {
        ProgressSink& sink;
        ~Record()
        {
            lastDone = sink.done.load();
            lastTotal = sink.total.load();
        }
    } record{sink};
    runWatched(work, sink, progress);
}

py::object renderEntry(py::object input, const RenderOptions& o, const py::object& progress)
{
    render::RenderJob job;
    job.scenePath = o.scene;
    if (o.res) job.resolution = {o.res->first, o.res->second};
    job.lighting = o.lighting;
    if (o.samples) job.samples = *o.samples;
    job.threads = o.threads;
    job.transparent = o.transparent;
    job.kappa = o.kappa;
    job.camera = vec3(o.camera);
    job.lookAt = vec3(o.lookAt);
    job.fov = o.fov;
    job.shutter = o.shutter;
    job.fps = o.fps;
    job.lodBias = o.lodBias;
    job.noLod = o.noLod;
    job.quiet = true;
    render::Image img;
    // With an output the job writes it (tone mapping, dithering, atomic file: cloudrender's
    // -o) and no array is made, so NumPy is not imported (a tenth of a second, more than
    // rendering a small grid).
    job.output = o.output;
    job.image = o.output.empty() ? &img : nullptr;
    ProgressSink sink;
    job.progress = &sink;
    if (PyCapsule_IsValid(input.ptr(), kSerializedCapsule)) {
        // An in-memory grid comes as the bytes the CLI would write (Grid._serialized()) and
        // cloudrender would read (its metadata sets κ and the clouds' altitudes; its levels
        // of detail are in them): the same image as rendering the written file, for the
        // cost of one serialisation.
        const auto* bytes = static_cast<const std::string*>(PyCapsule_GetPointer(input.ptr(), kSerializedCapsule));
        job.input = "<grid>";
        watchRender(
            [&] {
                const vdb::GridFile file("<grid>", bytes->data(), bytes->size());
                job.file = &file;
                render::runRenderJob(job);
            },
            sink, progress);
    } else {
        job.input = py::str(input);
        if (isFramePattern(job.input))
            throwUsage(job.input + ": a sequence pattern; render() renders one file (render each frame's path)");
        watchRender([&] { render::runRenderJob(job); }, sink, progress);
    }
    if (!o.output.empty()) return py::none();
    return imageArray(img);
}

void writeImageEntry(py::array_t<float, py::array::c_style | py::array::forcecast> array, const std::string& path, bool transparent)
{
    if (array.ndim() != 3 || array.shape(2) != 4 || array.shape(0) < 1 || array.shape(1) < 1)
        throw py::value_error("write_image: expected an H x W x 4 array of linear premultiplied RGBA, got shape " +
                              std::string(py::str(py::tuple(py::cast(std::vector<py::ssize_t>(array.shape(), array.shape() + array.ndim()))))));
    render::Image img;
    img.height = int(array.shape(0));
    img.width = int(array.shape(1));
    img.rgba.resize(size_t(array.size()));
    std::memcpy(img.rgba.data(), array.data(), img.rgba.size() * sizeof(float));
    py::gil_scoped_release release;
    render::writeImage(img, path, transparent, {});
}

} // namespace

void registerRender(py::module_& m)
{
    m.def(
        "render",
        [](py::object input, const std::string& scene, std::optional<std::pair<double, double>> res, const std::string& lighting,
           std::optional<int> samples, int threads, bool transparent, std::optional<double> kappa,
           std::optional<std::array<double, 3>> camera, std::optional<std::array<double, 3>> lookAt, std::optional<double> fov,
           std::optional<double> shutter, std::optional<double> fps, double lodBias, bool noLod, const std::string& output,
           py::object progress) {
            RenderOptions o{scene, res, lighting, samples, threads, transparent, kappa, camera, lookAt, fov, shutter, fps, lodBias, noLod, output};
            return renderEntry(std::move(input), o, progress);
        },
        py::arg("input"), py::arg("scene"), py::arg("res"), py::arg("lighting"), py::arg("samples"), py::arg("threads"),
        py::arg("transparent"), py::arg("kappa"), py::arg("camera"), py::arg("look_at"), py::arg("fov"), py::arg("shutter"),
        py::arg("fps"), py::arg("lod_bias"), py::arg("no_lod"), py::arg("output"), py::arg("progress"), "render a Grid or a VDB file: H x W x 4 float32, linear premultiplied RGBA");
    m.def("_last_render_work", [] { return std::make_pair(lastDone.load(), lastTotal.load()); },
          "(tile passes rendered, in all) of the last render, for tests of interruption");
    m.def("write_image", &writeImageEntry, py::arg("array"), py::arg("path"), py::arg("transparent"),
          "write an H x W x 4 linear premultiplied RGBA array as cloudrender writes images (.png, .exr)");
}

} // namespace cloudbake::python

PYBIND11_MODULE(_cloudrender, m)
{
    m.doc() = "cloudrender's C++ library (use the cloudbake package, which wraps it)";
    m.attr("__version__") = CLOUDBAKE_VERSION;
    cloudbake::python::registerErrors(m);
    cloudbake::python::registerRender(m);
}
