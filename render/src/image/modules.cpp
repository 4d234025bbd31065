#include "image/modules.h"

#include "cloudbake/system.h"

#include <dlfcn.h>

#include <vector>

namespace cloudbake::render {

void* findModuleSymbol(const ModulePaths& paths, const char* name)
{
    std::vector<std::string> candidates;
    if (const std::string exe = executablePath(); !exe.empty()) {
        const std::string dir = exe.substr(0, exe.find_last_of('/'));
        candidates.push_back(dir + "/" + paths.fileName);
        if (!paths.fromBin.empty()) candidates.push_back(dir + "/" + paths.fromBin);
        candidates.push_back(dir + "/../render/" + paths.fileName);
    }
    if (!paths.buildTree.empty()) candidates.push_back(paths.buildTree);
    if (!paths.installed.empty()) candidates.push_back(paths.installed);
    candidates.push_back(paths.fileName);
    for (const auto& c : candidates)
        if (void* h = ::dlopen(c.c_str(), RTLD_NOW | RTLD_LOCAL))
            if (void* sym = ::dlsym(h, name)) return sym;
    return nullptr;
}

ModulePaths exrModulePaths()
{
    ModulePaths paths;
    paths.fileName = "libcloudbake_render_exr.so";
#ifdef CLOUDBAKE_RENDER_EXR_MODULE_FROM_BIN
    paths.fromBin = CLOUDBAKE_RENDER_EXR_MODULE_FROM_BIN;
#endif
#ifdef CLOUDBAKE_RENDER_EXR_MODULE
    paths.buildTree = CLOUDBAKE_RENDER_EXR_MODULE;
#endif
#ifdef CLOUDBAKE_RENDER_EXR_MODULE_INSTALLED
    paths.installed = CLOUDBAKE_RENDER_EXR_MODULE_INSTALLED;
#endif
    return paths;
}

ModulePaths vdbModulePaths()
{
    ModulePaths paths;
    paths.fileName = "libcloudbake_render_vdbout.so";
#ifdef CLOUDBAKE_RENDER_VDBOUT_MODULE_FROM_BIN
    paths.fromBin = CLOUDBAKE_RENDER_VDBOUT_MODULE_FROM_BIN;
#endif
#ifdef CLOUDBAKE_RENDER_VDBOUT_MODULE
    paths.buildTree = CLOUDBAKE_RENDER_VDBOUT_MODULE;
#endif
#ifdef CLOUDBAKE_RENDER_VDBOUT_MODULE_INSTALLED
    paths.installed = CLOUDBAKE_RENDER_VDBOUT_MODULE_INSTALLED;
#endif
    return paths;
}

} // namespace cloudbake::render
