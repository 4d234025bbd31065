#include "cloudbake/atomic_output.h"

#include "cloudbake/error.h"
#include "cloudbake/signals.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace cloudbake {
namespace {

std::string folderOf(const std::string& path)
{
    const auto slash = path.find_last_of('/');
    if (slash == std::string::npos) return ".";
    if (slash == 0) return "/";
    return path.substr(0, slash);
}

std::string baseOf(const std::string& path)
{
    const auto slash = path.find_last_of('/');
    return slash == std::string::npos ? path : path.substr(slash + 1);
}

std::string osError(int err) { return std::strerror(err); }

} // namespace

void checkOutputPath(const std::string& target, const std::vector<std::string>& inputs)
{
    if (target.empty()) throwUsage("no output path given");
    if (target.back() == '/') throwOutput(target + ": the output path names a folder, expected a file");
    const std::string folder = folderOf(target);
    struct stat st;
    if (::stat(folder.c_str(), &st) != 0)
        throwOutput(target + ": cannot write: folder '" + folder + "': " + osError(errno));
    if (!S_ISDIR(st.st_mode)) throwOutput(target + ": cannot write: '" + folder + "' is not a folder");
    if (::access(folder.c_str(), W_OK) != 0)
        throwOutput(target + ": cannot write: folder '" + folder + "' is not writable (" + osError(errno) + ")");
    struct stat tst;
    if (::stat(target.c_str(), &tst) == 0) {
        if (S_ISDIR(tst.st_mode)) throwOutput(target + ": the output path is a folder, expected a file");
        for (const auto& in : inputs) {
            struct stat ist;
            if (::stat(in.c_str(), &ist) == 0 && ist.st_dev == tst.st_dev && ist.st_ino == tst.st_ino)
                throwOutput(target + ": the output path is the input file '" + in +
                            "'; choose another output so the input is not overwritten");
        }
    }
}

AtomicOutput::AtomicOutput(std::string target, const std::vector<std::string>& inputs)
    : mTarget(std::move(target))
{
    checkOutputPath(mTarget, inputs);
    // Keep the extension last so writers that dispatch on it (OIIO) still see it.
    std::string base = baseOf(mTarget);
    std::string ext;
    const auto dot = base.find_last_of('.');
    if (dot != std::string::npos && dot > 0) {
        ext = base.substr(dot);
        base = base.substr(0, dot);
    }
    std::string folder = folderOf(mTarget);
    std::string pattern = (folder == "." && mTarget.find('/') == std::string::npos ? std::string() : folder + "/") +
                          "." + base + ".tmp-XXXXXX" + ext;
    std::vector<char> buf(pattern.begin(), pattern.end());
    buf.push_back('\0');
    mFd = ::mkstemps(buf.data(), int(ext.size()));
    if (mFd < 0) throwOutput(mTarget + ": cannot create a temporary file in '" + folder + "': " + osError(errno));
    mTemp = buf.data();
    ::fchmod(mFd, 0644);
    mSlot = registerTempPath(mTemp.c_str());
}

AtomicOutput::~AtomicOutput()
{
    if (mFd >= 0) ::close(mFd);
    if (!mCommitted && !mTemp.empty()) ::unlink(mTemp.c_str());
    unregisterTempPath(mSlot);
}

void AtomicOutput::write(const void* data, size_t size)
{
    const char* p = static_cast<const char*>(data);
    while (size > 0) {
        const ssize_t n = ::write(mFd, p, size);
        if (n < 0) {
            if (errno == EINTR) continue;
            throwOutput(mTarget + ": write failed: " + osError(errno));
        }
        if (n == 0) throwOutput(mTarget + ": write failed: no space left");
        p += n;
        size -= size_t(n);
    }
}

void AtomicOutput::commit(size_t minSize)
{
    if (::fsync(mFd) != 0) throwOutput(mTarget + ": cannot flush to disk: " + osError(errno));
    struct stat st;
    if (::stat(mTemp.c_str(), &st) != 0) throwOutput(mTarget + ": temporary file vanished: " + osError(errno));
    if (size_t(st.st_size) < minSize)
        throwOutput(mTarget + ": the writer produced " + std::to_string(st.st_size) +
                    " bytes, expected at least " + std::to_string(minSize) + " (disk full or file size limit?)");
    if (::close(mFd) != 0) {
        mFd = -1;
        throwOutput(mTarget + ": cannot close: " + osError(errno));
    }
    mFd = -1;
    if (::rename(mTemp.c_str(), mTarget.c_str()) != 0)
        throwOutput(mTarget + ": cannot rename the finished file into place: " + osError(errno));
    mCommitted = true;
    unregisterTempPath(mSlot);
    mSlot = -1;
}

void writeFileAtomic(const std::string& target, const std::string& bytes, const std::vector<std::string>& inputs)
{
    AtomicOutput out(target, inputs);
    out.write(bytes.data(), bytes.size());
    out.commit(bytes.size());
}

} // namespace cloudbake
