// Per-thread stamp arrays over the vertex slots, for finding distinct neighbours in parallel
// passes without sorting: a thread marks w with the vertex it is looking at, and w was met
// already for that vertex exactly when its slot holds that mark.
#pragma once

#include <tbb/enumerable_thread_specific.h>

#include <cstddef>
#include <vector>

#include "plateau/types.hpp"

namespace plateau {

class ThreadStamps {
 public:
  explicit ThreadStamps(Index slots) : slots_(static_cast<std::size_t>(slots)) {}
  /// This thread's array, one slot per vertex, every slot -1 when first handed out.
  std::vector<Index>& local() {
    std::vector<Index>& s = stamps_.local();
    if (s.size() != slots_) s.assign(slots_, -1);
    return s;
  }

 private:
  std::size_t slots_;
  tbb::enumerable_thread_specific<std::vector<Index>> stamps_;
};

}  // namespace plateau
