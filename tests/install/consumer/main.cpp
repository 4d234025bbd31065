// consumer OUTDIR — bake a small template in memory with cloudbake::bake, write it as a
// .vdb, read it back with cloudbake::render::loadFogGrid, render a small image and write
// it as a PNG. Prints one line per step; any mismatch exits 1.
#include "cloudbake/bake/baker.h"
#include "cloudbake/bake/density.h"
#include "cloudbake/bake/instance.h"
#include "cloudbake/bake/vdb_io.h"
#include "cloudbake/error.h"
#include "cloudbake/render/camera.h"
#include "cloudbake/render/grid_io.h"
#include "cloudbake/render/image_io.h"
#include "cloudbake/render/marcher.h"
#include "cloudbake/render/scene.h"

#include <cstdio>
#include <optional>
#include <string>

namespace bake = cloudbake::bake;
namespace render = cloudbake::render;

static const char* kTemplate = R"({
  "cloudbake": 1,
  "name": "consumer puff",
  "voxel_size": 10,
  "noise": { "seed": 3 },
  "ellipsoids": [
    { "center": [0, 100, 0], "radii": [120, 60, 90] },
    { "center": [60, 120, 20], "radii": [70, 50, 60] }
  ]
})";

static int fail(const std::string& what)
{
    std::fprintf(stderr, "consumer: FAILED: %s\n", what.c_str());
    return 1;
}

int main(int argc, char** argv)
{
    if (argc != 2) return fail("usage: consumer OUTDIR");
    const std::string dir = argv[1];
    return cloudbake::runMain("consumer", [&]() -> int {
        // Bake: parse → instances → density field → grid.
        const bake::BakeInput input = bake::parseInput(kTemplate, dir + "/puff.json");
        const std::vector<bake::Instance> instances = bake::instantiate(input, bake::InstanceOptions{});
        const double voxelSize = bake::resolveVoxelSize(input, std::nullopt, nullptr);
        const bake::DensityField field = bake::buildDensityField(instances, voxelSize);
        const bake::BakedGrid grid = bake::bakeGrid(field, voxelSize, nullptr, bake::SourceRef{});
        if (grid.activeVoxels == 0) return fail("the bake is empty");
        std::printf("baked \"%s\": %llu active voxels, voxel %g m\n", input.name().c_str(),
                    (unsigned long long)grid.activeVoxels, voxelSize);

        bake::GridMetadata meta;
        meta.name = input.name();
        meta.source = input.text;
        meta.sourceKind = input.kindName();
        meta.noiseSeed = input.tmpl.noise.seed;
        meta.voxelSize = voxelSize;
        const std::string vdb = dir + "/puff.vdb";
        const size_t bytes = bake::writeGrid(grid, meta, vdb, /*half=*/false, {});
        std::printf("wrote %s: %zu bytes\n", vdb.c_str(), bytes);

        // Read back and render (the format's default camera framing, shading and sky).
        const render::FogGrid fog = render::loadFogGrid(vdb, "");
        std::printf("read %s: grid %s, %llu active voxels\n", vdb.c_str(), fog.name().c_str(),
                    (unsigned long long)fog.activeVoxelCount());
        if (fog.activeVoxelCount() != grid.activeVoxels) return fail("the grid read back differs from the bake");

        render::RenderScene scene;
        scene.camera.width = 48;
        scene.camera.height = 32;
        const render::Camera camera = render::frameCamera(scene.camera, fog.worldBBox());
        render::RenderOptions options;
        options.transparent = true;  // alpha = the cloud's opacity
        options.quiet = true;
        const render::Image img = render::renderImage(fog, camera, scene, options);
        int covered = 0;
        const int pixels = img.width * img.height;
        for (int i = 0; i < pixels; ++i) covered += img.rgba[size_t(i) * 4 + 3] > 0.01f;
        std::printf("rendered %dx%d: %d of %d pixels covered\n", img.width, img.height, covered, pixels);
        if (covered == 0 || covered == pixels) return fail("the cloud is not framed in the image");

        const std::string png = dir + "/puff.png";
        render::writeImage(img, png, /*alpha=*/true, {vdb});
        std::printf("wrote %s\n", png.c_str());
        std::printf("consumer: ok\n");
        return 0;
    });
}
