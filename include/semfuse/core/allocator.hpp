#pragma once
/// Heap settings for a pipeline that allocates the same large buffers every frame.
///
/// Per scan and per camera frame the stages allocate outputs of several MB (class probabilities:
/// 3.8 MB per OS0-128 scan, 6 MB per segmented 424x240 image). glibc serves such blocks with mmap
/// or gives freed heap tops back to the system, so each new block starts as untouched pages:
/// one page fault per 4 KiB: 536 per LidarSegmenter::segment call on OS0-128 scans (46 with
/// reuse_freed_memory(), and the call 3–4 ms faster in the same slow phase of this machine).

namespace semfuse {

/// Keeps freed memory in the process for reuse: blocks up to 32 MiB come from the heap, and heap
/// tops are given back to the system only above 1 GiB free. The process keeps its peak heap
/// (bounded: the pipeline's queues are), later frames reuse touched pages. Call once, early in
/// main(), before threads start. Returns false where the C library has no such settings (then
/// nothing changes).
bool reuse_freed_memory();

}  // namespace semfuse
