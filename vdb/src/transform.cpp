// vdb/transform.cpp — maps → affine (see transform.h).
#include "transform.h"

#include <string>

namespace cloudbake::vdb {

Affine readTransform(ByteCursor& c, bool* linear)
{
    const std::string type = c.readString("transform type");
    auto vec3 = [&](const char* what) {
        const double x = c.read<double>(what), y = c.read<double>(what), z = c.read<double>(what);
        return Vec3{x, y, z};
    };
    Affine a;
    if (linear) *linear = true;
    if (type == "AffineMap" || type == "UnitaryMap") {
        for (int r = 0; r < kAffineMatrixDim; ++r)
            for (int col = 0; col < kAffineMatrixDim; ++col) a.m[r][col] = c.read<double>("transform matrix");
    } else if (type == "ScaleMap" || type == "UniformScaleMap" || type == "ScaleTranslateMap" || type == "UniformScaleTranslateMap") {
        const bool translate = type.find("Translate") != std::string::npos;
        const Vec3 t = translate ? vec3("transform translation") : Vec3{0, 0, 0};
        const Vec3 s = vec3("transform scale");
        c.skip(kScaleMapDerivedBytes, "transform scale data");  // voxel size, inverse scale, 1/s², 1/(2s)
        a.m[0][0] = s.x;
        a.m[1][1] = s.y;
        a.m[2][2] = s.z;
        a.m[3][0] = t.x;
        a.m[3][1] = t.y;
        a.m[3][2] = t.z;
    } else if (type == "TranslationMap") {
        const Vec3 t = vec3("transform translation");
        a.m[3][0] = t.x;
        a.m[3][1] = t.y;
        a.m[3][2] = t.z;
    } else if (type == "NonlinearFrustumMap") {
        c.skip(kFrustumFieldsBytes, "frustum box, taper and depth");
        readTransform(c);  // its second, linear map (read past: the frustum is refused)
        if (linear) *linear = false;
    } else {
        c.fail("unknown transform type '" + type + "'");
    }
    return a;
}

} // namespace cloudbake::vdb
