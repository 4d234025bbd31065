// page_buffer.cpp — see page_buffer.h.
#include "cloudbake/vdb/page_buffer.h"

#include <cstdint>
#include <sys/mman.h>

namespace cloudbake::vdb {

namespace {
constexpr size_t kHugePage = PageBuffer::kHugePage, kMinHugeRequest = PageBuffer::kMinHugeRequest;
// From a quarter of a huge page up, one zeroed 2 MiB page beats 128+ separate faults.
size_t mappedSize(size_t bytes) { return bytes >= kMinHugeRequest ? (bytes + kHugePage - 1) / kHugePage * kHugePage : bytes; }
} // namespace

void* PageBuffer::map(size_t bytes, bool noReserve)
{
    if (bytes == 0) return nullptr;
    const size_t size = mappedSize(bytes);
    if (size < kHugePage) {
        void* p = ::mmap(nullptr, size, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | (noReserve ? MAP_NORESERVE : 0), -1, 0);
        if (p == MAP_FAILED) throw std::bad_alloc();
        return p;
    }
    void* p = mapHuge(size, noReserve);
    if (!p) throw std::bad_alloc();
    return p;
}

void* PageBuffer::mapHuge(size_t bytes, bool noReserve) noexcept
{
    const size_t size = (bytes + kHugePage - 1) / kHugePage * kHugePage;
    if (size == 0) return nullptr;
    // Huge pages need 2 MiB alignment: map one more, keep the aligned part.
    void* p = ::mmap(nullptr, size + kHugePage, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS | (noReserve ? MAP_NORESERVE : 0), -1, 0);
    if (p == MAP_FAILED) return nullptr;
    const uintptr_t start = reinterpret_cast<uintptr_t>(p), aligned = (start + kHugePage - 1) / kHugePage * kHugePage;
    if (aligned > start) ::munmap(p, aligned - start);
    ::munmap(reinterpret_cast<void*>(aligned + size), start + kHugePage - aligned);
    ::madvise(reinterpret_cast<void*>(aligned), size, MADV_HUGEPAGE);  // a hint; fine to be refused
    return reinterpret_cast<void*>(aligned);
}

void PageBuffer::unmap(void* p, size_t bytes) noexcept
{
    if (p) ::munmap(p, mappedSize(bytes));
}

PageBuffer::PageBuffer(size_t bytes, bool noReserve) : mData(map(bytes, noReserve)), mSize(bytes) {}
PageBuffer::~PageBuffer() { unmap(mData, mSize); }

} // namespace cloudbake::vdb
