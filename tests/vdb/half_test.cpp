// The project's one half-float codec (cloudbake/vdb/half.h) against Imath's half, which
// OpenVDB and OpenEXR use: every one of the 65,536 codes decodes to the same float, bit
// for bit (NaN payloads and the sign of zero included).
#include "cloudbake/vdb/half.h"

#include <Imath/half.h>
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>

TEST(Half, EveryCodeDecodesLikeImath)
{
    for (uint32_t code = 0; code <= 0xffffu; ++code) {
        Imath::half h;
        h.setBits(uint16_t(code));
        const float ref = float(h), got = cloudbake::vdb::halfToFloat(uint16_t(code));
        uint32_t refBits, gotBits;
        std::memcpy(&refBits, &ref, 4);
        std::memcpy(&gotBits, &got, 4);
        ASSERT_EQ(gotBits, refBits) << "half code 0x" << std::hex << code;
    }
}
