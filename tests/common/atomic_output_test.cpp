#include "cloudbake/atomic_output.h"
#include "cloudbake/error.h"

#include <gtest/gtest.h>

#include <dirent.h>
#include <fstream>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

using namespace cloudbake;

namespace {
std::string tempDir()
{
    char tmpl[] = "/tmp/cloudbake-atomic-XXXXXX";
    return ::mkdtemp(tmpl);
}
int entries(const std::string& dir)
{
    int n = 0;
    DIR* d = ::opendir(dir.c_str());
    while (dirent* e = ::readdir(d)) if (e->d_name[0] != '.' || (e->d_name[1] && e->d_name[1] != '.')) ++n;
    ::closedir(d);
    return n;
}
std::string slurp(const std::string& p)
{
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}
} // namespace

TEST(AtomicOutput, CommitReplacesTargetAndLeavesNoTemporary)
{
    const std::string dir = tempDir();
    writeFileAtomic(dir + "/a.txt", "old");
    writeFileAtomic(dir + "/a.txt", "new");
    EXPECT_EQ(slurp(dir + "/a.txt"), "new");
    EXPECT_EQ(entries(dir), 1);
}

TEST(AtomicOutput, AbandonedOutputKeepsPreviousFile)
{
    const std::string dir = tempDir();
    writeFileAtomic(dir + "/a.txt", "old");
    {
        AtomicOutput out(dir + "/a.txt");
        out.write("partial", 7);
    }
    EXPECT_EQ(slurp(dir + "/a.txt"), "old");
    EXPECT_EQ(entries(dir), 1);
}

TEST(AtomicOutput, RefusesMissingFolderAndInputAsOutput)
{
    const std::string dir = tempDir();
    try {
        writeFileAtomic(dir + "/missing/a.txt", "x");
        FAIL();
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Output);
    }
    writeFileAtomic(dir + "/in.txt", "input");
    try {
        writeFileAtomic(dir + "/./in.txt", "x", {dir + "/in.txt"});
        FAIL();
    } catch (const Error& e) {
        EXPECT_EQ(e.code(), ExitCode::Output);
    }
    EXPECT_EQ(slurp(dir + "/in.txt"), "input");
}
