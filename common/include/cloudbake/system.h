// cloudbake/system.h — facts about the machine used for limits.
#pragma once

#include <cstdint>
#include <string>

namespace cloudbake {

// Physical memory in bytes (sysconf); 0 when unknown.
uint64_t physicalMemoryBytes();

// Default --max-voxels: active voxels whose build-time cost (about 16 bytes each with
// leaf overhead, value and mask, plus the write buffer) fits in half of physical memory.
uint64_t defaultMaxVoxels();

// The running executable's absolute path (/proc/self/exe); "" when unknown. What the
// programs find their modules and their other build beside.
std::string executablePath();

// Hard limit on an image side, pixels (the scene format's camera.resolution and --res).
constexpr int kMaxImageSide = 65536;

} // namespace cloudbake
