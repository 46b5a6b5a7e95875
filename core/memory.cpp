#include "core/memory.h"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace facerig {

namespace {
constexpr int kMappedBlockBytes = 32 << 20;  // glibc's largest threshold: blocks under it come from the heap
constexpr int kKeptFreeBytes = 256 << 20;    // free memory at the heap's top kept, not trimmed
}  // namespace

void keep_freed_memory() {
#if defined(__GLIBC__)
  mallopt(M_MMAP_THRESHOLD, kMappedBlockBytes);
  mallopt(M_TRIM_THRESHOLD, kKeptFreeBytes);
#endif
}

}  // namespace facerig
