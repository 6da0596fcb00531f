// Process-wide allocator setting shared by the front ends.
#pragma once

namespace plateau {

/// Has glibc's allocator keep freed memory for reuse rather than map each large array afresh. A
/// step allocates and frees the same large arrays (edge lists, grids, the limiter's and the volume
/// correction's work arrays) over and over, and each fresh page costs a fault: on the bubble of a
/// million vertices at one thread, 7.6 s per step against 6.7 s with the memory kept, which costs
/// about 6 % more peak memory (heap fragments that are no longer handed back). Does nothing if the
/// user has set any of glibc's MALLOC_* variables (those take effect instead). Call it first
/// thing in main(), before any allocation worth keeping.
void keep_freed_memory();

}  // namespace plateau
