// bindings.h — what the parts of the `_cloudbake` extension share: how a cloudbake::Error
// becomes a Python exception, and the registration of each part.
#pragma once

#include <pybind11/pybind11.h>

namespace cloudbake::python {

// cloudbake::Error → the matching exception of cloudbake._errors (InputError, LimitError,
// OutputError; KeyboardInterrupt for an interruption), its message exactly the CLI's.
void registerErrors(pybind11::module_& m);

// Grid, load() and bake() (bake.cpp); render() and write_image() (render.cpp).
void registerBake(pybind11::module_& m);
void registerRender(pybind11::module_& m);

} // namespace cloudbake::python
