// grid.h — the Python `Grid`: one baked grid held in memory (its OpenVDB tree and the
// metadata the CLI would write with it), shared by the Python objects that refer to it.
#pragma once

#include "cloudbake/bake/in_memory.h"

#include <pybind11/pybind11.h>

#include <memory>

namespace cloudbake::python {

struct Grid {
    explicit Grid(std::shared_ptr<const bake::BakedFrame> f) : frame(std::move(f)) {}
    std::shared_ptr<const bake::BakedFrame> frame;
};

// The class and its methods (grid.cpp).
void registerGrid(pybind11::module_& m);

} // namespace cloudbake::python
