// vdb/byte_cursor.cpp — the cursor's failure messages and variable-length reads.
#include "byte_cursor.h"

namespace cloudbake::vdb {

void ByteCursor::fail(const std::string& what) const
{
    throw FormatError{what + " (at byte offset " + std::to_string(mPos) + ")"};
}

void ByteCursor::failSeek(size_t p, const char* what) const
{
    fail(std::string(what) + " points to byte " + std::to_string(p) + ", past the end (" + std::to_string(mEnd) + ")");
}

void ByteCursor::failNeed(uint64_t n, const char* what) const
{
    fail(std::string("truncated: ") + what + " needs " + std::to_string(n) + " bytes, only " + std::to_string(remaining()) +
         " remain");
}

std::string ByteCursor::readString(const char* what)
{
    const uint32_t len = read<uint32_t>(what);
    need(len, what);
    std::string s(reinterpret_cast<const char*>(mData + mPos), len);
    mPos += len;
    return s;
}

bool ByteCursor::readBool(const char* what)
{
    const uint8_t b = read<uint8_t>(what);
    if (b > 1) fail(std::string(what) + " is " + std::to_string(b) + ", expected a bool (0 or 1)");
    return b == 1;
}

} // namespace cloudbake::vdb
