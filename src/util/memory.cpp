#include "plateau/memory.hpp"

#include <malloc.h>

#include <climits>
#include <cstdlib>
#include <initializer_list>

namespace plateau {

void keep_freed_memory() {
  for (const char* name : {"MALLOC_MMAP_MAX_", "MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_",
                           "MALLOC_TOP_PAD_"}) {
    if (std::getenv(name) != nullptr) return;
  }
  mallopt(M_MMAP_MAX, 0);              // large blocks come from the heap too, and return to it
  mallopt(M_TRIM_THRESHOLD, INT_MAX);  // the heap's free top is kept
  mallopt(M_TOP_PAD, 64 << 20);        // and grown in steps of 64 MiB
}

}  // namespace plateau
