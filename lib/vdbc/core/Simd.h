/// @file Simd.h
/// @brief The SIMD batches of regular sampling (BrickMap::trilinearRun8,
/// TransferFunction::classify8, segmentOpacities8): AVX2 intrinsics where the compiler targets
/// x86-64, used when the CPU has AVX2 (checked once at run time); elsewhere the scalar code.
/// Only the .cpp files that hold the kernels include this (the kernels are compiled with
/// __attribute__((target("avx2"))), the rest of the library for the baseline x86-64).
#pragma once

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define VDBC_SIMD_AVX2 1
#endif

namespace vdbc {
namespace detail {

/// Whether this CPU runs the AVX2 kernels.
inline bool cpuHasAvx2()
{
#ifdef VDBC_SIMD_AVX2
    static const bool sAvx2 = __builtin_cpu_supports("avx2");
    return sAvx2;
#else
    return false;
#endif
}

} // namespace detail
} // namespace vdbc
