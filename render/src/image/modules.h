// image/modules.h (private to render/src) — the output modules cloudrender loads on demand
// (the EXR writer over OpenImageIO, the light-grid writer over OpenVDB): their libraries
// cost more start-up time than a whole render, so only a run that writes such a file pays.
#pragma once

#include <string>

namespace cloudbake::render {

// Where one module may be: its file name, and its paths relative to the executable's folder
// once installed (bin/ → lib/cloudbake/), in the build tree and at its install path (for
// programs that link the installed library); empty strings are skipped.
struct ModulePaths {
    std::string fileName;
    std::string fromBin;
    std::string buildTree;
    std::string installed;
};

// The symbol `name` of the first module found: beside the executable, at `fromBin` relative
// to it, in the build tree's render/ beside it, at `buildTree`, at `installed`, then on the
// loader's path. nullptr when none loads or none has the symbol.
void* findModuleSymbol(const ModulePaths& paths, const char* name);

// cloudrender's two modules: the EXR writer (libcloudbake_render_exr.so, over OpenImageIO) and
// the OpenVDB one (libcloudbake_render_vdbout.so: the light-grid writer, the velocity reader).
ModulePaths exrModulePaths();
ModulePaths vdbModulePaths();

} // namespace cloudbake::render
