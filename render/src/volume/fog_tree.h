// fog_tree.h — the decoded grid's tree (cloudbake/vdb/tree.h) under the renderer's names,
// and the zero stencils the marcher skips by (fog_tree.cpp).
#pragma once

#include "cloudbake/vdb/tree.h"

namespace cloudbake::render {

using vdb::BlockLevel;
using vdb::FogAccessor;
using vdb::FogGridData;
using vdb::FogTree;
using vdb::kLeavesPerBlockLog2;
using vdb::LeafInBlockLevel;
using vdb::LeafLevel;
using vdb::LowerLevel;
using vdb::NodeLevel;
using vdb::UpperLevel;

// Set every leaf's zeroStencil from the tree's values (in parallel; the tree complete).
void markZeroStencils(FogTree& tree);

} // namespace cloudbake::render
