// The extensions the project's code is compiled for: this file gets the same flags as every
// other (-march=native, the portable preset's baseline, or CMAKE_CXX_FLAGS), so the compiler's
// predefined macros here are those of the whole build. Constant data only: nothing here runs.
#include "orchestrator/cli/instruction_sets.h"

#ifndef TRIAX_COMPILED_TARGET
#define TRIAX_COMPILED_TARGET "unknown"
#endif

namespace triax::cli {

// A null entry ends the list, so that it is never empty (a baseline x86-64 build needs none).
const char* const kCompiledInstructionSets[] = {
#ifdef __SSE3__
    "sse3",
#endif
#ifdef __SSSE3__
    "ssse3",
#endif
#ifdef __SSE4_1__
    "sse4.1",
#endif
#ifdef __SSE4_2__
    "sse4.2",
#endif
#ifdef __SSE4A__
    "sse4a",
#endif
#ifdef __POPCNT__
    "popcnt",
#endif
#ifdef __AES__
    "aes",
#endif
#ifdef __PCLMUL__
    "pclmul",
#endif
#ifdef __AVX__
    "avx",
#endif
#ifdef __AVX2__
    "avx2",
#endif
#ifdef __FMA__
    "fma",
#endif
#ifdef __F16C__
    "f16c",
#endif
#ifdef __BMI__
    "bmi",
#endif
#ifdef __BMI2__
    "bmi2",
#endif
#ifdef __LZCNT__
    "lzcnt",
#endif
#ifdef __MOVBE__
    "movbe",
#endif
#ifdef __AVX512F__
    "avx512f",
#endif
#ifdef __AVX512VL__
    "avx512vl",
#endif
#ifdef __AVX512BW__
    "avx512bw",
#endif
#ifdef __AVX512DQ__
    "avx512dq",
#endif
#ifdef __AVX512CD__
    "avx512cd",
#endif
#ifdef __AVX512VBMI__
    "avx512vbmi",
#endif
#ifdef __AVX512IFMA__
    "avx512ifma",
#endif
#ifdef __AVX512VNNI__
    "avx512vnni",
#endif
#ifdef __AVX512VBMI2__
    "avx512vbmi2",
#endif
#ifdef __AVX512BITALG__
    "avx512bitalg",
#endif
#ifdef __AVX512VPOPCNTDQ__
    "avx512vpopcntdq",
#endif
#ifdef __AVX512BF16__
    "avx512bf16",
#endif
    nullptr,
};

const std::size_t kCompiledInstructionSetCount =
    sizeof(kCompiledInstructionSets) / sizeof(kCompiledInstructionSets[0]) - 1;
const char* const kCompiledTarget = TRIAX_COMPILED_TARGET;

}  // namespace triax::cli
