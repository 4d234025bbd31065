// How a cloudbake::Error becomes a Python exception, for both extensions (bindings.h).
#include "bindings.h"

#include "cloudbake/error.h"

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
