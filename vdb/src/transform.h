// vdb/transform.h — a grid's transform (Transform::read, file version >= 219) as the
// affine index → world map the renderer uses.
#pragma once

#include "byte_cursor.h"

#include "cloudbake/vdb/tree.h"

namespace cloudbake::vdb {

// A map type name, then the map's fields (openvdb/math/Maps.h read()): AffineMap,
// UnitaryMap, the four scale maps and TranslationMap become an Affine. A
// NonlinearFrustumMap is read past (its fields and its second, linear map), returns the
// identity and sets *linear to false, which the caller refuses where it matters.
Affine readTransform(ByteCursor& c, bool* linear = nullptr);

} // namespace cloudbake::vdb
