// vdb/byte_cursor.h — bounds-checked reading of a VDB file's bytes. Every read checks the
// remaining length first; a failure throws FormatError with the byte offset, which the
// public API (grid_io.cpp) turns into Error(Input) naming the file.
#pragma once

#include "format.h"

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <string>

namespace cloudbake::vdb {

// A malformed, truncated or unsupported file; `message` says what and where.
struct FormatError {
    std::string message;
};

class ByteCursor {
public:
    // The bytes [0, size) of `data`; reading starts at 0 (see seek()).
    ByteCursor(const uint8_t* data, size_t size) : mData(data), mEnd(size) {}
    size_t pos() const { return mPos; }
    size_t end() const { return mEnd; }
    size_t remaining() const { return mEnd - mPos; }
    const uint8_t* here() const { return mData + mPos; }

    void seek(size_t p, const char* what)
    {
        if (p > mEnd) failSeek(p, what);
        mPos = p;
    }
    [[noreturn]] void fail(const std::string& what) const;
    void need(uint64_t n, const char* what) const
    {
        if (n > remaining()) failNeed(n, what);
    }
    template <typename T>
    T read(const char* what)
    {
        need(sizeof(T), what);
        T v;
        std::memcpy(&v, mData + mPos, sizeof(T));
        mPos += sizeof(T);
        return v;
    }
    void skip(uint64_t n, const char* what)
    {
        need(n, what);
        mPos += size_t(n);
    }
    std::string readString(const char* what);  // uint32 length, then the bytes
    bool readBool(const char* what);           // one byte, 0 or 1
    // `words` 64-bit mask words (possibly unaligned in the file).
    void readMask(uint64_t* dest, size_t words, const char* what)
    {
        need(words * kMaskWordBytes, what);
        std::memcpy(dest, mData + mPos, words * kMaskWordBytes);
        mPos += words * kMaskWordBytes;
    }

private:
    [[noreturn]] void failSeek(size_t p, const char* what) const;
    [[noreturn]] void failNeed(uint64_t n, const char* what) const;

    const uint8_t* mData;
    size_t mEnd;
    size_t mPos = 0;
};

} // namespace cloudbake::vdb
