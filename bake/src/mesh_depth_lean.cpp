// MeshDepth in the lean `cloudbake` (backend.h): a mesh's SDF needs OpenVDB's meshToVolume,
// so the lean backend refuses inputs with meshes before anything is built (the run goes to
// cloudbake-openvdb), and these are never reached; if they were, the run would still go
// there, since nothing has been written yet.
#include "cloudbake/bake/backend.h"
#include "cloudbake/bake/mesh_depth.h"

namespace cloudbake::bake {

struct MeshDepth::Impl {};

MeshDepth::MeshDepth(std::vector<Vec3>, std::shared_ptr<const format::MeshGeometry>, double, std::string file)
    : mFile(std::move(file))
{
    throw NeedsOpenVdb("meshes (OpenVDB's meshToVolume)");
}
MeshDepth::~MeshDepth() = default;
void MeshDepth::build() const { throw NeedsOpenVdb("meshes"); }
void MeshDepth::leafR2(const int32_t*, double*) const { throw NeedsOpenVdb("meshes"); }
double MeshDepth::r2At(const Vec3&) const { throw NeedsOpenVdb("meshes"); }
float MeshDepth::distanceAt(int32_t, int32_t, int32_t) const { throw NeedsOpenVdb("meshes"); }
double MeshDepth::maxDepth() const { throw NeedsOpenVdb("meshes"); }
uint64_t MeshDepth::interiorVoxels() const { throw NeedsOpenVdb("meshes"); }

} // namespace cloudbake::bake
