// vdb/topology.h — a float grid's tree (Tree::readTopology, RootNode / InternalNode /
// LeafNode read{Topology,Buffers}) in three steps, each a plain function:
//  1. countTree(): walk the grid's transform, topology and leaf buffers once, checking
//     every chunk (internal-node chunks are decompressed, leaf chunks only checked), and
//     count the nodes: the memory check comes before any allocation;
//  2. planTree(): walk them again with the counts, allocating the tree, decoding the
//     internal nodes' tiles and recording where each leaf's chunk lies;
//  3. decodeLeaves(): decompress the leaf chunks in parallel (TBB), each into its own
//     leaf, and reduce the active count, boxes and maximum in leaf order, so the result
//     does not depend on the thread count.
// Both walks share one walker (topology.cpp) so that they accept exactly the same bytes.
#pragma once

#include "archive.h"
#include "values.h"

#include "cloudbake/vdb/tree.h"

#include <cstddef>
#include <cstdint>
#include <vector>

namespace cloudbake::vdb {

// Where one leaf's buffer lies in the file: its value mask, then its compressed values.
struct LeafChunk {
    size_t begin = 0, end = 0;
    int32_t origin[3] = {0, 0, 0};
};

// What decodeLeaves needs from planTree: the leaf chunks in tree order and their codec.
struct TreePlan {
    std::vector<LeafChunk> chunks;
    ValueCodec codec;
};

// Step 1, for grid `g` of the file bytes [0, size). Bounded by g.endPos, or by the file
// in a stream (`stream`: no grid offsets), where it also sets g.blockPos and g.endPos.
TreeCounts countTree(const uint8_t* data, size_t size, GridRecord& g, bool stream);

// Approximate bytes the decoded tree takes for these counts (with `decoded` of its leaves
// decoded and the others only their masks: a partial read).
double treeBytes(const TreeCounts& counts);
double treeBytes(const TreeCounts& counts, uint64_t decoded);

// Step 2: the transform into out.indexToWorld (a frustum is refused), the nodes into
// out.tree, sized by `counts` (a tree that differs from them fails).
// `noReserve`: the leaves' room as address space only (a partial read touches some).
TreePlan planTree(const uint8_t* data, GridRecord& g, const TreeCounts& counts, FogGridData& out, bool noReserve = false);

// Step 3: every leaf (or those whose `keep` byte is set: the others only their value masks,
// FogTree::stubOf), and out's active count, index and node boxes and maximum value.
void decodeLeaves(const uint8_t* data, const TreePlan& plan, FogGridData& out, const std::vector<uint8_t>* keep = nullptr);

// The leaves whose `keep` byte is clear left out of the tree (before decodeLeaves, which then
// decodes every leaf left): their lower node's slot a background tile, a lower node left
// with nothing a background tile of its upper node; plan.chunks and the leaf indices
// compacted in tree order.
void dropLeaves(TreePlan& plan, FogTree& tree, const std::vector<uint8_t>& keep);

// The active count, index and node boxes and maximum value of a built tree whose leaf i
// lies at chunks[i].origin (decodeLeaves' last step; the NanoVDB reader's too).
void summarizeTree(const std::vector<LeafChunk>& chunks, FogGridData& out);

// A lower node's tile activity (value mask without the children) and its occupied32 bits.
void setLowerMasks(FogTree::Lower& low, const uint64_t* childMask, const uint64_t* valueMask);

} // namespace cloudbake::vdb
