/// @file
/// @brief Compiler hints used across the core: restrict, forced inlining and prefetching. None
/// of them changes a result.
#pragma once

#include <cstddef>

#if defined(__GNUC__) || defined(__clang__) || defined(_MSC_VER)
#define PROBEPLACE_RESTRICT __restrict
#else
#define PROBEPLACE_RESTRICT
#endif

/// Forces a lambda or function inline where GCC's heuristics leave a hot call (a lambda
/// called from several places in a loop).
#if defined(__GNUC__)
#define PROBEPLACE_ALWAYS_INLINE __attribute__((always_inline))
#else
#define PROBEPLACE_ALWAYS_INLINE
#endif

/// Asks for the cache line holding `address` to be fetched for reading, for loops that know
/// their next random accesses before they make them (the simplifier's trials on large sets
/// wait on memory more than on arithmetic).
#if defined(__GNUC__) || defined(__clang__)
#define PROBEPLACE_PREFETCH(address) __builtin_prefetch(address)
#elif defined(_MSC_VER) && (defined(_M_X64) || defined(_M_IX86))
#include <xmmintrin.h>
#define PROBEPLACE_PREFETCH(address) _mm_prefetch(reinterpret_cast<const char*>(address), _MM_HINT_T0)
#else
#define PROBEPLACE_PREFETCH(address) ((void)(address))
#endif

namespace probeplace {
namespace detail {
/// Prefetches every cache line of [address, address + bytes), wherever the range starts.
inline void prefetch_range(const void* address, std::size_t bytes) {
    const char* const first = static_cast<const char*>(address);
    for (std::size_t b = 0; b < bytes; b += 64) PROBEPLACE_PREFETCH(first + b);
    if (bytes > 0) PROBEPLACE_PREFETCH(first + bytes - 1);  // the last line of an unaligned range
}
}  // namespace detail
}  // namespace probeplace
