// light/vdbout_plugin.h (private to render/src) — the C interface of the OpenVDB writer
// module libcloudbake_render_vdbout.so (vdbout_plugin.cpp), loaded on demand by
// light_export.cpp. Plain arrays only: the module is the only code that includes OpenVDB.
#pragma once

#include <cstddef>
#include <cstdint>

extern "C" {

// One grid: leafCount leaves of 8³ voxels, OpenVDB's offset order (x·64 + y·8 + z).
struct CloudbakeVdbOutGrid {
    const char* name;
    int channels;             // 1: FloatGrid; 3: Vec3SGrid (values interleaved RGB)
    float background;         // per channel
    size_t leafCount;
    const int32_t* origins;   // 3 per leaf
    const uint64_t* masks;    // 8 words per leaf: the active voxels
    const float* values;      // 512·channels per leaf (inactive voxels too)
    size_t metaCount;         // string metadata
    const char* const* metaKeys;
    const char* const* metaValues;
};

// Write the grids, fog volumes sharing the transform indexToWorld (4×4, row-major, row
// vectors: world = [i j k 1]·M), to `path`. 0, or 1 with a message in `error`.
using CloudbakeWriteVdbFn = int (*)(const char* path, const double* indexToWorld, const CloudbakeVdbOutGrid* grids,
                                     size_t gridCount, char* error, size_t errorSize);
int cloudbake_write_vdb(const char* path, const double* indexToWorld, const CloudbakeVdbOutGrid* grids, size_t gridCount,
                        char* error, size_t errorSize);
}
