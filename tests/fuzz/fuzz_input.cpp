// libFuzzer target: cloudbake::bake::parseInput (templates and scenes) on arbitrary bytes,
// then instantiate() and resolveVoxelSize() on whatever parses.
//
// Properties, beyond "does not crash, hang or allocate without bound":
//  - the only exceptions are cloudbake::Error with ExitCode::Usage (a located message
//    "FILE:LINE:COLUMN: ..." naming fuzz.json or the template it read) or ExitCode::Input
//    (a scene's template could not be read);
//  - an accepted input yields finite, positive voxel sizes, radii and scales, and finite
//    centres and translations for every placed instance (NaN/Inf never leave the parser).
// Scenes may name "t.json": LLVMFuzzerInitialize writes a valid template there, next to
// the fuzzed file, so scene inputs reach the template loader and field generation.
#include "cloudbake/bake/instance.h"
#include "cloudbake/error.h"

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <unistd.h>

namespace {

std::string gDir;
std::string gFile;

const char* kTemplate = R"({
  "cloudbake": 1,
  "name": "fuzz seed",
  "voxel_size": 20.0,
  "noise": { "seed": 0, "space": "ellipsoid", "scale": 1.0, "octaves": 0 },
  "threshold": { "boundary": 0.6, "falloff": 2.0 },
  "ellipsoids": [ { "center": [0, 1200, 0], "radii": [700, 350, 500] } ],
  "variation": { "seed": 1, "position": 0.5, "radius": 0.1 }
}
)";

[[noreturn]] void violated(const char* what, const std::string& detail)
{
    std::fprintf(stderr, "fuzz_input: property violated: %s: %s\n", what, detail.c_str());
    std::abort();
}

bool located(const std::string& m)
{
    // "<dir>/fuzz.json:L:C: " or "<dir>/t.json:L:C: " somewhere in the message.
    for (const char* name : {"fuzz.json:", "t.json:"}) {
        size_t at = m.find(name);
        while (at != std::string::npos) {
            int line = 0, column = 0;
            if (std::sscanf(m.c_str() + at + std::string(name).size(), "%d:%d:", &line, &column) == 2 && line >= 1 &&
                column >= 1)
                return true;
            at = m.find(name, at + 1);
        }
    }
    return false;
}

void finiteVec(const cloudbake::Vec3& v, const char* what)
{
    for (int i = 0; i < 3; ++i)
        if (!std::isfinite(v[i])) violated(what, "non-finite component");
}

} // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***)
{
    char tmpl[] = "/tmp/fuzz_input.XXXXXX";
    const char* d = ::mkdtemp(tmpl);
    if (!d) std::abort();
    gDir = d;
    gFile = gDir + "/fuzz.json";
    std::ofstream(gDir + "/t.json") << kTemplate;
    return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size)
{
    if (gDir.empty()) LLVMFuzzerInitialize(nullptr, nullptr);
    const std::string text(reinterpret_cast<const char*>(data), size);
    using namespace cloudbake::bake;
    try {
        const BakeInput in = parseInput(text, gFile);
        SourceRef ref;
        const double voxel = resolveVoxelSize(in, std::nullopt, &ref);
        if (!(voxel > 0.0) || !std::isfinite(voxel)) violated("voxel size finite and > 0", std::to_string(voxel));
        const std::vector<Instance> instances = instantiate(in, InstanceOptions{});
        if (instances.empty()) violated("an accepted input places at least one cloud", "");
        for (const Instance& inst : instances) {
            if (!(inst.scale > 0.0) || !std::isfinite(inst.scale)) violated("instance scale finite and > 0", "");
            if (!std::isfinite(inst.rotate_y)) violated("instance rotation finite", "");
            finiteVec(inst.translate, "instance translation finite");
            if (inst.ellipsoids.empty()) violated("an instance has ellipsoids", "");
            for (const Ellipsoid& e : inst.ellipsoids) {
                finiteVec(e.center, "ellipsoid centre finite");
                finiteVec(e.radii, "ellipsoid radii finite");
                for (int i = 0; i < 3; ++i)
                    if (!(e.radii[i] > 0.0)) violated("ellipsoid radii > 0", std::to_string(e.radii[i]));
            }
        }
    } catch (const cloudbake::Error& e) {
        const std::string m = e.what();
        if (e.code() == cloudbake::ExitCode::Usage) {
            if (!located(m) && m.find("--") != 0) violated("usage errors carry FILE:LINE:COLUMN", m);
        } else if (e.code() != cloudbake::ExitCode::Input) {
            violated("errors are usage (2) or input (3) errors", std::to_string(int(e.code())) + ": " + m);
        }
    }
    return 0;
}
