#include "huge_pages.hpp"

#include <SuiteSparse_config.h>
#include <sys/mman.h>

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <mutex>

namespace trackbed::continuum::detail {
namespace {

constexpr std::size_t kHugePage = std::size_t{2} << 20;
constexpr std::size_t kLargeBlock = std::size_t{4} << 20;

void* huge_malloc(std::size_t bytes) {
  if (bytes < kLargeBlock) return std::malloc(bytes);
  const std::size_t rounded = (bytes + kHugePage - 1) / kHugePage * kHugePage;
  void* p = std::aligned_alloc(kHugePage, rounded);
  if (p) advise_huge_pages(p, rounded);
  return p;
}

void* huge_calloc(std::size_t n, std::size_t size) {
  if (size != 0 && n > static_cast<std::size_t>(-1) / size) return nullptr;
  const std::size_t bytes = n * size;
  if (bytes < kLargeBlock) return std::calloc(n, size);
  void* p = huge_malloc(bytes);
  if (p) std::memset(p, 0, bytes);  // the block may be reused heap memory
  return p;
}

void* huge_realloc(void* old, std::size_t bytes) {
  if (bytes < kLargeBlock || old == nullptr)
    return old ? std::realloc(old, bytes) : huge_malloc(bytes);
  // CHOLMOD shrinks or grows its factor arrays in place; a plain realloc keeps
  // the contents (the alignment may be lost, which only costs the advice).
  void* p = std::realloc(old, bytes);
  if (p) advise_huge_pages(p, bytes);
  return p;
}

}  // namespace

namespace {
/// TRACKBED_NO_HUGE_PAGES=1 in the environment turns the advice off (for
/// measurements, or a kernel where compaction stalls hurt more than faults).
bool huge_pages_enabled() {
  static const bool enabled = std::getenv("TRACKBED_NO_HUGE_PAGES") == nullptr;
  return enabled;
}
}  // namespace

void advise_huge_pages(void* p, std::size_t bytes) noexcept {
  if (!huge_pages_enabled()) return;
#ifdef MADV_HUGEPAGE
  const auto begin = reinterpret_cast<std::uintptr_t>(p);
  const std::uintptr_t first = (begin + kHugePage - 1) / kHugePage * kHugePage;
  const std::uintptr_t last = (begin + bytes) / kHugePage * kHugePage;
  if (last > first)
    (void)madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);  // advice only
#else
  (void)p;
  (void)bytes;
#endif
}

void advise_huge_pages(PatternMatrix& m) noexcept {
  const auto nnz = static_cast<std::size_t>(m.data().allocatedSize());
  advise_huge_pages(m.valuePtr(), nnz * sizeof(double));
  advise_huge_pages(m.innerIndexPtr(), nnz * sizeof(int));
}

void zero_like(const PatternMatrix& from, PatternMatrix& to) {
  to.resize(from.rows(), from.cols());
  to.resizeNonZeros(from.nonZeros());
  advise_huge_pages(to);
  std::copy(from.outerIndexPtr(), from.outerIndexPtr() + from.outerSize() + 1, to.outerIndexPtr());
  std::copy(from.innerIndexPtr(), from.innerIndexPtr() + from.nonZeros(), to.innerIndexPtr());
  std::fill(to.valuePtr(), to.valuePtr() + to.nonZeros(), 0.0);
}

void use_huge_pages_in_cholmod() noexcept {
  static std::once_flag once;
  std::call_once(once, [] {
    SuiteSparse_config.malloc_func = huge_malloc;
    SuiteSparse_config.calloc_func = huge_calloc;
    SuiteSparse_config.realloc_func = huge_realloc;
    SuiteSparse_config.free_func = std::free;
  });
}

}  // namespace trackbed::continuum::detail
