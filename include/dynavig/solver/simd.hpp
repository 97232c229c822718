#pragma once
// Run-time SIMD dispatch of the solver's kernels (the Schur pass, solver.hpp; the supernodal factorisation,
// supernodal.hpp; the accumulation's run sums, problem.hpp) on GCC / Clang for x86; other architectures and compilers compile the portable kernels
// only. A build for AVX2 (-march=native) dispatches too. Every level computes the same operations per entry
// in the same order (no FMA), so in a build for the x86-64 baseline the results are bit-identical whatever the
// CPU (a build for a CPU with FMA lets the compiler contract the portable code); tests lower the limit to
// compare the levels on one CPU.

#include <algorithm>
#include <atomic>

#if !defined(DYNAVIG_SOLVER_AVX2_DISPATCH)
#if (defined(__GNUC__) || defined(__clang__)) && (defined(__x86_64__) || defined(__i386__))
#define DYNAVIG_SOLVER_AVX2_DISPATCH 1
#else
#define DYNAVIG_SOLVER_AVX2_DISPATCH 0
#endif
#endif
#if DYNAVIG_SOLVER_AVX2_DISPATCH
#include <immintrin.h>
#endif

namespace dynavig::solver::detail {

// The widest kernels the solver may take where the CPU has them: kSimdAvx512, kSimdAvx2 or kSimdPortable.
enum SimdLevel : int { kSimdPortable = 0, kSimdAvx2 = 1, kSimdAvx512 = 2 };
inline std::atomic<int>& simd_level_limit() {
  static std::atomic<int> limit{kSimdAvx512};
  return limit;
}

// The level the kernels take: the CPU's widest, capped by simd_level_limit().
inline int simd_level() {
#if DYNAVIG_SOLVER_AVX2_DISPATCH
  static const int has = __builtin_cpu_supports("avx512f") ? kSimdAvx512
                         : __builtin_cpu_supports("avx2")  ? kSimdAvx2
                                                           : kSimdPortable;
  return std::min(has, simd_level_limit().load(std::memory_order_relaxed));
#else
  return kSimdPortable;
#endif
}

}  // namespace dynavig::solver::detail
