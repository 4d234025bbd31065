// cloudbake/atomic_output.h — output that appears whole or not at all.
//
// A temporary file is created in the target's folder (same filesystem, so the final
// rename is atomic), registered with the signal handler, and renamed over the target
// by commit() after an fsync. Destroying an uncommitted AtomicOutput deletes the
// temporary file, so an exception anywhere leaves the previous target intact.
// All failures throw Error(ExitCode::Output) naming the path and the OS reason.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

namespace cloudbake {

class AtomicOutput {
public:
    // `inputs` are files the program reads: writing over one of them is refused
    // (checked by device and inode, so another spelling of the same path is caught).
    explicit AtomicOutput(std::string target, const std::vector<std::string>& inputs = {});
    ~AtomicOutput();
    AtomicOutput(const AtomicOutput&) = delete;
    AtomicOutput& operator=(const AtomicOutput&) = delete;

    const std::string& target() const { return mTarget; }
    // Path of the temporary file, for writers that want a file name (OIIO, NanoVDB).
    const std::string& tempPath() const { return mTemp; }

    // Append bytes through the open descriptor; every short write is an error (EFBIG, ENOSPC).
    void write(const void* data, size_t size);

    // fsync the temporary file, check its size is at least `minSize` bytes (a writer
    // that failed silently leaves it short), then rename it over the target.
    void commit(size_t minSize = 1);

private:
    std::string mTarget;
    std::string mTemp;
    int mFd = -1;
    int mSlot = -1;
    bool mCommitted = false;
};

// Refuse early (before any work) when the target's folder is missing or not writable,
// or the target is one of the inputs. AtomicOutput's constructor does the same checks;
// this lets a CLI fail before a long bake.
void checkOutputPath(const std::string& target, const std::vector<std::string>& inputs = {});

// Write `bytes` to `target` atomically.
void writeFileAtomic(const std::string& target, const std::string& bytes,
                     const std::vector<std::string>& inputs = {});

} // namespace cloudbake
