// bindings.h — what the parts of the `_cloudbake` and `_cloudrender` extensions share: how a
// cloudbake::Error becomes a Python exception (errors.cpp), and the registration of each part.
#pragma once

#include <pybind11/pybind11.h>

namespace cloudbake::python {

// The name of the capsule in which Grid._serialized() passes a grid's .vdb bytes (a
// std::string) to render(): the two extensions share no types, only this.
constexpr const char* kSerializedCapsule = "cloudbake.vdb_bytes";

// cloudbake::Error → the matching exception of cloudbake._errors (InputError, LimitError,
// OutputError; KeyboardInterrupt for an interruption), its message exactly the CLI's.
void registerErrors(pybind11::module_& m);

// Grid, load() and bake() (bake.cpp, _cloudbake); render() and write_image() (render.cpp,
// _cloudrender).
void registerBake(pybind11::module_& m);
void registerRender(pybind11::module_& m);

} // namespace cloudbake::python
