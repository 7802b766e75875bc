#pragma once
// Transparent huge pages for the large arrays of the FE solvers (private to
// trackbed::continuum). Each first touch of a fresh 4 KiB page costs a page
// fault, and on a virtual machine a fault costs microseconds: measured on the
// reference mesh (20,031 DOFs; pattern 2.9 M nonzeros, Cholesky factor 7.1 M),
// the faults and the kernel's page zeroing were half the CPU time of a linear
// static solve, and 2 MiB pages removed most of them (852 ms -> 405 ms CPU
// with glibc's malloc.hugetlb tunable). The tunable needs the environment at
// process start, so the library advises its own large arrays instead and routes
// CHOLMOD's allocations (its factor) through an allocator that does the same.
// Where the kernel's THP mode is "never", madvise is a harmless no-op.

#include <Eigen/SparseCore>

#include <cstddef>

namespace trackbed::continuum::detail {

/// madvise(MADV_HUGEPAGE) on the 2 MiB-aligned part of [p, p + bytes) if it
/// holds at least one huge page; call before the memory is first touched.
void advise_huge_pages(void* p, std::size_t bytes) noexcept;

/// Installs (once per process) SuiteSparse allocation functions that place
/// large blocks (>= 4 MiB) on 2 MiB boundaries and advise huge pages for them;
/// smaller blocks go to malloc unchanged. free() releases both kinds.
void use_huge_pages_in_cholmod() noexcept;

/// Sparse matrix of the assembled systems (= continuum::SparseMatrix).
using PatternMatrix = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;

/// Advises huge pages for the index and value arrays of a compressed matrix
/// whose arrays have just been allocated (resizeNonZeros) and not yet touched.
void advise_huge_pages(PatternMatrix& m) noexcept;

/// `to` = the pattern of `from` with zero values, with huge pages advised
/// before the arrays are first written (a plain copy would touch them at once).
void zero_like(const PatternMatrix& from, PatternMatrix& to);

}  // namespace trackbed::continuum::detail
