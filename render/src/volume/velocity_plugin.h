// volume/velocity_plugin.h (private to render/src) — the C interface of the velocity reader in
// the OpenVDB module libcloudbake_render_vdbout.so (velocity_plugin.cpp), loaded on demand by
// velocity_field.cpp for --shutter. Plain arrays only: the module is the only code that
// includes OpenVDB, and cloudrender's own reader (vdb/) decodes float grids only.
#pragma once

#include <cstddef>
#include <cstdint>

extern "C" {

// Read the Vec3s grid `gridName` of the .vdb file `path` at every voxel of `leafCount` leaves
// of 8³ voxels (origins: 3 per leaf, index coordinates of a grid whose index-to-world map is
// `indexToWorld`, 4×4 row-major, row vectors: world = [i j k 1]·M). values: 512·3 floats per
// leaf, in OpenVDB's offset order (x·64 + y·8 + z), the vector at that voxel's world position
// (the grid's value there when both grids share a transform, else trilinear). Returns 0, or
// 1 with a message in `error` (no such grid, not a Vec3s grid, an unreadable file).
using CloudbakeReadVelocityFn = int (*)(const char* path, const char* gridName, const double* indexToWorld, size_t leafCount,
                                        const int32_t* origins, float* values, char* error, size_t errorSize);
int cloudbake_read_velocity(const char* path, const char* gridName, const double* indexToWorld, size_t leafCount,
                            const int32_t* origins, float* values, char* error, size_t errorSize);
}
