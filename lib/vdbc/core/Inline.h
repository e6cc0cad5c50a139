/// @file Inline.h
/// @brief VDBC_ALWAYS_INLINE: for the per-sample functions of the ray loop (reconstruction,
/// classification, compositing), which GCC would otherwise keep partly out of line: one call
/// per sample, measured at a quarter of the ray loop's time (docs/BENCHMARKS.md).
#pragma once

#if defined(__GNUC__) || defined(__clang__)
#define VDBC_ALWAYS_INLINE inline __attribute__((always_inline))
/// After a lambda's parameter list: [&](double t) VDBC_INLINE_LAMBDA { ... }
#define VDBC_INLINE_LAMBDA __attribute__((always_inline))
#else
#define VDBC_ALWAYS_INLINE inline
#define VDBC_INLINE_LAMBDA
#endif
