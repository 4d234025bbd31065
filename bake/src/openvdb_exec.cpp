// The lean `cloudbake` hands a run it cannot do to cloudbake-openvdb (see backend.h).
#include "cloudbake/bake/backend.h"

#include "cloudbake/error.h"
#include "cloudbake/system.h"

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include <unistd.h>

namespace cloudbake::bake {

void execOpenVdbBuild(char** argv, const std::string& why)
{
    const std::string self = executablePath();
    const std::string dir = self.empty() ? std::string() : self.substr(0, self.find_last_of('/'));
    // Beside this executable (the build tree), then the install layout relative to it
    // (bin/ → libexec/cloudbake/), then the install path itself.
    std::vector<std::string> candidates;
    if (!dir.empty()) {
        candidates.push_back(dir + "/cloudbake-openvdb");
#ifdef CLOUDBAKE_OPENVDB_FROM_BIN
        candidates.push_back(dir + "/" CLOUDBAKE_OPENVDB_FROM_BIN);
#endif
    }
#ifdef CLOUDBAKE_OPENVDB_INSTALLED
    candidates.push_back(CLOUDBAKE_OPENVDB_INSTALLED);
#endif
    if (!self.empty()) ::setenv("CLOUDBAKE_EXECUTABLE", self.c_str(), /*overwrite=*/0);
    if (std::getenv("CLOUDBAKE_PROFILE")) std::fprintf(stderr, "profile: %s: handed to cloudbake-openvdb\n", why.c_str());
    std::string tried;
    for (const std::string& c : candidates) {
        if (::access(c.c_str(), X_OK) != 0) {
            tried += (tried.empty() ? "" : ", ") + c;
            continue;
        }
        ::execv(c.c_str(), argv);
        tried += (tried.empty() ? "" : ", ") + c + " (" + std::strerror(errno) + ")";
    }
    throw Error(ExitCode::Failure, "this run needs cloudbake-openvdb, the build with OpenVDB (" + why +
                                       "), and it is not installed; looked for " + tried);
}

} // namespace cloudbake::bake
