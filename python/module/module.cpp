// _cloudbake — the baking half of the `cloudbake` Python package (python/cloudbake/):
// load(), bake() and Grid, cloudbake's library (and OpenVDB) called in-process. Rendering is
// the separate extension _cloudrender (render.cpp), which does not load OpenVDB, as
// cloudrender does not: `cloudbake.render(path)` pays only cloudrender's start-up. The
// package's __init__.py wraps these functions with Python signatures and docstrings and
// imports each extension when it is first needed; errors are raised as the exceptions of
// cloudbake._errors, with the message the CLI prints after "cloudbake: ".
#include "bindings.h"

#include <openvdb/openvdb.h>

namespace py = pybind11;

PYBIND11_MODULE(_cloudbake, m)
{
    m.doc() = "cloudbake's C++ library (use the cloudbake package, which wraps it)";
    m.attr("__version__") = CLOUDBAKE_VERSION;
    // OpenVDB's metadata and grid types are registered once per process (the bake writes
    // through OpenVDB's serialisers).
    openvdb::initialize();
    cloudbake::python::registerErrors(m);
    cloudbake::python::registerBake(m);
}
