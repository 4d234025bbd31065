// The `cloudbake` executable's operator new[] / delete[]: arrays of exactly 2048 bytes, which
// is every leaf buffer of the baked grid (OpenVDB's LeafBuffer holds new float[512]), come
// from one anonymous mapping madvised for transparent huge pages; everything else from the
// usual heap.
//
// Why: glibc's heap gives the leaf buffers fresh 4 KiB pages, and on this project's virtual
// machines each first touch of a page costs several microseconds: a big bake is hundreds of
// thousands of them, over a tenth of its time. One 2 MiB page is one fault. The mapping is
// address space only until a buffer is written; freed buffers are reused (a free list), not
// given back. When the mapping cannot be had (an address-space limit) or is full, the heap
// serves them. Linked into the executable only: a consumer of cloudbake::bake keeps its own
// allocator.
#include "cloudbake/vdb/page_buffer.h"

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <mutex>
#include <new>

#include <sys/resource.h>
#include <unistd.h>

namespace {

constexpr size_t kBlock = 2048;                 // sizeof(float[512])
constexpr size_t kHugePage = cloudbake::vdb::PageBuffer::kHugePage;

class BufferPool {
public:
    BufferPool()
    {
        // As much address space as the machine has memory (no leaf grid can be larger), and at
        // most half of an address-space limit (the rest is the heap's, the libraries', the
        // stacks'; the bake's memory budget counts the limit too).
        const long pages = ::sysconf(_SC_PHYS_PAGES), pageSize = ::sysconf(_SC_PAGESIZE);
        if (pages <= 0 || pageSize <= 0) return;
        size_t bytes = size_t(pages) * size_t(pageSize);
        rlimit as{};
        if (::getrlimit(RLIMIT_AS, &as) == 0 && as.rlim_cur != RLIM_INFINITY && size_t(as.rlim_cur / 2) < bytes)
            bytes = size_t(as.rlim_cur / 2);
        bytes = bytes / kHugePage * kHugePage;
        if (bytes == 0) return;
        // The project's huge-page mapping (aligned to a huge page, so that every 2 MiB of it can
        // be one), address space only until written.
        char* base = static_cast<char*>(cloudbake::vdb::PageBuffer::mapHuge(bytes, /*noReserve=*/true));
        if (!base) return;
        mBase = base;
        mEnd = base + bytes;
    }

    void* allocate()
    {
        {
            std::lock_guard<std::mutex> lock(mMutex);
            if (mFree) {
                Node* n = mFree;
                mFree = n->next;
                return n;
            }
        }
        const size_t at = mNext.fetch_add(kBlock, std::memory_order_relaxed);
        return mBase && at + kBlock <= size_t(mEnd - mBase) ? mBase + at : nullptr;
    }

    bool owns(const void* p) const { return p >= mBase && p < mEnd; }

    void release(void* p)
    {
        std::lock_guard<std::mutex> lock(mMutex);
        Node* n = static_cast<Node*>(p);
        n->next = mFree;
        mFree = n;
    }

private:
    struct Node {
        Node* next;
    };
    char* mBase = nullptr;
    char* mEnd = nullptr;
    std::atomic<size_t> mNext{0};
    std::mutex mMutex;
    Node* mFree = nullptr;
};

BufferPool& pool()
{
    static BufferPool* const instance = new BufferPool;  // never destroyed: buffers may be freed after main
    return *instance;
}

bool poolReady = false;  // set in main's static initialisation: no pool before (or for) the runtime's own start-up
struct Start {
    Start()
    {
        pool();
        poolReady = true;
    }
} start;

} // namespace

void* operator new[](std::size_t size)
{
    if (size == kBlock && poolReady)
        if (void* p = pool().allocate()) return p;
    return ::operator new(size);
}

void* operator new[](std::size_t size, const std::nothrow_t&) noexcept
{
    if (size == kBlock && poolReady)
        if (void* p = pool().allocate()) return p;
    return ::operator new(size, std::nothrow);
}

void operator delete[](void* p) noexcept
{
    if (poolReady && pool().owns(p)) return pool().release(p);
    ::operator delete(p);
}

void operator delete[](void* p, std::size_t) noexcept { operator delete[](p); }

void operator delete[](void* p, const std::nothrow_t&) noexcept { operator delete[](p); }
