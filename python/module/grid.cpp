// The Python `Grid` (grid.h): properties read off the OpenVDB grid and the metadata, a
// dense NumPy copy, and writing through cloudbake's own writer (vdb_io.h), so a Grid's file
// has the CLI's bytes.
#include "grid.h"
#include "bindings.h"

#include "cloudbake/bake/vdb_io.h"
#include "output/vdb_file.h"

#include <openvdb/openvdb.h>
#include <openvdb/tools/Dense.h>

#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <array>
#include <limits>

namespace py = pybind11;

namespace cloudbake::python {
namespace {

openvdb::FloatGrid::ConstPtr vdbGrid(const Grid& g) { return std::static_pointer_cast<const openvdb::FloatGrid>(g.frame->grid.grid); }

using IndexBox = std::pair<std::array<int64_t, 3>, std::array<int64_t, 3>>;

IndexBox activeBox(const Grid& g) { return {g.frame->grid.activeMin, g.frame->grid.activeMax}; }

// The density as a dense float32 array over an inclusive index box, indexed [x, y, z] (x
// slowest, z fastest): pyopenvdb's copyToArray layout (OpenVDB's tools::Dense LayoutZYX).
py::array_t<float> toNumpy(const Grid& g, std::optional<IndexBox> box)
{
    const IndexBox b = box ? *box : activeBox(g);
    std::array<size_t, 3> shape{};
    for (int a = 0; a < 3; ++a) {
        const int64_t n = b.second[size_t(a)] - b.first[size_t(a)] + 1;
        if (n < 0 || b.first[size_t(a)] < std::numeric_limits<int32_t>::min() || b.second[size_t(a)] > std::numeric_limits<int32_t>::max())
            throw py::value_error("box: expected ((imin, jmin, kmin), (imax, jmax, kmax)), inclusive, min <= max + 1, within 32-bit indices");
        shape[size_t(a)] = size_t(n);
    }
    if (g.frame->grid.activeVoxels == 0 && !box) shape = {0, 0, 0};
    py::array_t<float> out({shape[0], shape[1], shape[2]});
    if (out.size() == 0) return out;
    float* data = out.mutable_data();
    {
        py::gil_scoped_release release;
        const openvdb::CoordBBox cb(openvdb::Coord(int32_t(b.first[0]), int32_t(b.first[1]), int32_t(b.first[2])),
                                    openvdb::Coord(int32_t(b.second[0]), int32_t(b.second[1]), int32_t(b.second[2])));
        openvdb::tools::Dense<float, openvdb::tools::LayoutZYX> dense(cb, data);
        openvdb::tools::copyToDense(*vdbGrid(g), dense);
    }
    return out;
}

// OpenVDB's 4×4 (row vectors: the translation is the last row), as pyopenvdb gives it.
py::array_t<double> transformOf(const Grid& g)
{
    const openvdb::Mat4d mat = vdbGrid(g)->transform().baseMap()->getAffineMap()->getMat4();
    py::array_t<double> out({4, 4});
    auto r = out.mutable_unchecked<2>();
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) r(i, j) = mat(i, j);
    return out;
}

// The grid's metadata as the file will hold it: its class and name, and cloudbake's keys.
py::dict metadataOf(const Grid& g)
{
    py::dict d;
    d["class"] = "fog volume";
    d["name"] = vdbGrid(g)->getName();
    for (const bake::vdbfile::CloudbakeMetadata& e : bake::vdbfile::cloudbakeMetadata(g.frame->meta))
        std::visit([&](const auto& v) { d[py::str(e.name)] = v; }, e.value);
    return d;
}

} // namespace

void registerGrid(py::module_& m)
{
    py::class_<Grid>(m, "Grid", "a baked density grid in memory (see the cloudbake package's docs)")
        .def_property_readonly("voxel_size", [](const Grid& g) { return g.frame->grid.voxelSize; }, "voxel size in world units (metres)")
        .def_property_readonly("transform", &transformOf,
                               "4x4 index-to-world matrix, OpenVDB's convention (row vectors, translation in the last row)")
        .def_property_readonly("active_bbox", &activeBox, "inclusive index box of the active voxels: ([i, j, k], [i, j, k])")
        .def_property_readonly("active_voxel_count", [](const Grid& g) { return g.frame->grid.activeVoxels; }, "voxels with density > 0")
        .def_property_readonly("leaf_count", [](const Grid& g) { return g.frame->grid.leafCount; }, "8x8x8 leaves of the tree")
        .def_property_readonly("frame", [](const Grid& g) -> py::object {
            return g.frame->frame < 0 ? py::object(py::none()) : py::object(py::int_(g.frame->frame));
        }, "the frame number of a sequence's grid; None for a still grid")
        .def_property_readonly("has_velocity", [](const Grid& g) { return bool(g.frame->grid.velocity); },
                               "whether the file will hold the velocity grid (an animated frame's, m/s)")
        .def_property_readonly("metadata", &metadataOf, "the metadata the file will hold: class, name and cloudbake's keys")
        .def("to_numpy", &toNumpy, py::arg("box") = py::none(),
             "dense float32 copy over an inclusive index box (default: the active box), indexed [x, y, z] like "
             "pyopenvdb's copyToArray")
        .def(
            "write",
            [](const Grid& g, const std::string& path, bool half) {
                py::gil_scoped_release release;
                return bake::writeGrid(g.frame->grid, g.frame->meta, path, half, g.frame->inputs);
            },
            py::arg("path"), py::arg("half") = false,
            "write .vdb or .nvdb (half: 16-bit floats) with the CLI's bytes, atomically; returns the bytes written")
        .def(
            "to_bytes",
            [](const Grid& g, const std::string& format, bool half) {
                std::string bytes;
                {
                    py::gil_scoped_release release;
                    bytes = bake::serializeGrid(g.frame->grid, g.frame->meta, bake::outputFormatFor("grid." + format), half);
                }
                return py::bytes(bytes);
            },
            py::arg("format") = "vdb", py::arg("half") = false, "the file's bytes (format \"vdb\" or \"nvdb\")")
        .def(
            "_serialized",
            [](const Grid& g) {
                // The .vdb bytes for _cloudrender.render(), handed over without a copy into a
                // Python bytes object (kSerializedCapsule, bindings.h).
                auto bytes = std::make_unique<std::string>();
                {
                    py::gil_scoped_release release;
                    *bytes = bake::serializeGrid(g.frame->grid, g.frame->meta, bake::OutputFormat::Vdb, false);
                }
                py::capsule capsule(bytes.get(), kSerializedCapsule, [](PyObject* c) {
                    delete static_cast<std::string*>(PyCapsule_GetPointer(c, kSerializedCapsule));
                });
                bytes.release();
                return capsule;
            },
            "the .vdb bytes write() would write, in a capsule for render()");
}

} // namespace cloudbake::python
