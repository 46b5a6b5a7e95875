// How the process's allocator treats the memory it frees.
#pragma once

namespace facerig {

// Keeps freed memory in the process for its next allocations instead of handing large
// blocks back to the system (glibc's malloc; elsewhere nothing changes). Search, training,
// registration and evaluation allocate and free matrices of a megabyte or more by the
// thousand, and glibc maps each such block afresh: a page fault every 4 KiB, the kernel
// zeroing each page (a 1000-frame control-point search took 64 s, 35 of them in the
// kernel, and 29 s with this). Results are unchanged; the process keeps up to
// kKeptFreeBytes it no longer uses instead of returning it at once. Call once, first thing
// in main.
void keep_freed_memory();

}  // namespace facerig
