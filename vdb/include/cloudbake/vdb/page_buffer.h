// cloudbake/vdb/page_buffer.h — large zero-filled arrays straight from the kernel, with
// transparent huge pages asked for.
//
// Why: a fresh multi-megabyte array from malloc costs one page fault per 4 KiB page on
// first touch (2048 for the 8 MiB of leaves of a million-voxel cloud); on a virtual
// machine each fault costs microseconds, and together they took longer than decoding the
// file. In 2 MiB huge pages the same array takes a handful of faults.
#pragma once

#include <cstddef>
#include <new>
#include <utility>

namespace cloudbake::vdb {

class PageBuffer {
public:
    PageBuffer() = default;
    explicit PageBuffer(size_t bytes, bool noReserve = false);  // zero-filled; throws std::bad_alloc
    ~PageBuffer();
    PageBuffer(PageBuffer&& o) noexcept : mData(std::exchange(o.mData, nullptr)), mSize(std::exchange(o.mSize, 0)) {}
    PageBuffer& operator=(PageBuffer&& o) noexcept
    {
        std::swap(mData, o.mData);
        std::swap(mSize, o.mSize);
        return *this;
    }
    PageBuffer(const PageBuffer&) = delete;
    PageBuffer& operator=(const PageBuffer&) = delete;
    void* data() const { return mData; }
    size_t size() const { return mSize; }

    // Requests from this size up are mapped in whole 2 MiB huge pages.
    static constexpr size_t kHugePage = size_t(2) << 20;
    static constexpr size_t kMinHugeRequest = kHugePage / 4;

    // The mapping itself (also PageAllocator's): unmap takes the size map was given.
    static void* map(size_t bytes, bool noReserve = false);  // throws std::bad_alloc
    static void unmap(void* p, size_t bytes) noexcept;
    // The huge-page mapping under map() for 2 MiB and up (and under the cloudbake
    // executable's leaf-buffer pool, bake/huge_page_buffers.cpp): `bytes` rounded up to whole
    // huge pages, aligned to one and madvised for them; nullptr when the kernel refuses.
    // `noReserve`: address space only (MAP_NORESERVE), for a pool as large as the memory.
    // Unmap with unmap(p, bytes) (bytes >= kHugePage).
    static void* mapHuge(size_t bytes, bool noReserve = false) noexcept;

private:
    void* mData = nullptr;
    size_t mSize = 0;
};

// std::allocator for arrays big enough for huge pages through PageBuffer's mapping; small ones use new.
template <typename T>
struct PageAllocator {
    using value_type = T;
    PageAllocator() = default;
    template <typename U>
    PageAllocator(const PageAllocator<U>&) noexcept {}
    T* allocate(size_t n)
    {
        const size_t bytes = n * sizeof(T);
        if (bytes < PageBuffer::kMinHugeRequest) return static_cast<T*>(::operator new(bytes));
        return static_cast<T*>(PageBuffer::map(bytes));
    }
    void deallocate(T* p, size_t n) noexcept
    {
        const size_t bytes = n * sizeof(T);
        if (bytes < PageBuffer::kMinHugeRequest) {
            ::operator delete(p);
            return;
        }
        PageBuffer::unmap(p, bytes);
    }
    template <typename U>
    bool operator==(const PageAllocator<U>&) const noexcept { return true; }
    template <typename U>
    bool operator!=(const PageAllocator<U>&) const noexcept { return false; }
};

} // namespace cloudbake::vdb
