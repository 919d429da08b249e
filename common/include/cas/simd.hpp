// The vector paths of the numerics: SSE2 pairs where the compiler targets
// SSE2, AVX2 where the processor has it (chosen at run time). Each computes,
// lane by lane, the very IEEE operations of the scalar loop it replaces (no
// fused multiply-add, no reassociation), so the results are the same doubles
// either way. This switch turns them off, process-wide, for the tests that
// check that claim (and for anyone who wants to see it).
#pragma once

// CAS_AVX2_PATH: the compiler can build AVX2 functions (GCC or clang on
// x86-64, `__attribute__((target("avx2")))`); whether they run is
// avx2_paths()'s answer at run time.
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define CAS_AVX2_PATH 1
#endif

namespace cas {

// True unless set_vector_paths(false).
bool vector_paths();
void set_vector_paths(bool on);
// The processor has AVX2 and vector_paths() is on.
bool avx2_paths();

}  // namespace cas
