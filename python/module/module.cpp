// _cloudbake — the C++ half of the `cloudbake` Python package (python/cloudbake/): the
// library of both executables called in-process. The package's __init__.py wraps these
// functions with Python signatures and docstrings; errors are raised as the exceptions of
// cloudbake._errors, with the message the CLI prints after "cloudbake: ".
#include "bindings.h"

#include "cloudbake/error.h"

#include <openvdb/openvdb.h>

namespace py = pybind11;

namespace cloudbake::python {

void registerErrors(py::module_& m)
{
    (void)m;
    py::register_exception_translator([](std::exception_ptr p) {
        try {
            if (p) std::rethrow_exception(p);
        } catch (const Error& e) {
            if (e.code() == ExitCode::Interrupted) {
                PyErr_SetString(PyExc_KeyboardInterrupt, e.what());
                return;
            }
            // The exception classes live in Python (cloudbake/_errors.py), where their
            // attributes are parsed from the message.
            py::object made = py::module_::import("cloudbake._errors").attr("from_cli")(int(e.code()), std::string(e.what()));
            PyErr_SetObject(reinterpret_cast<PyObject*>(Py_TYPE(made.ptr())), made.ptr());
        }
    });
}

} // namespace cloudbake::python

PYBIND11_MODULE(_cloudbake, m)
{
    m.doc() = "cloudbake's C++ library (use the cloudbake package, which wraps it)";
    m.attr("__version__") = CLOUDBAKE_VERSION;
    // OpenVDB's metadata and grid types are registered once per process (the bake writes
    // through OpenVDB's serialisers).
    openvdb::initialize();
    cloudbake::python::registerErrors(m);
    cloudbake::python::registerBake(m);
    cloudbake::python::registerRender(m);
}
