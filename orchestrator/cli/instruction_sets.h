#pragma once
// The instruction-set extensions this build was compiled for, and the start-up check that the CPU
// has them (docs/cluster.md, "Which build for which nodes"). A plain C-style interface on purpose:
// the check runs before any code compiled for those extensions, so it must share no inline
// function (whose one linked copy might be an AVX one) with the rest of the program.
#include <cstddef>

namespace triax::cli {

/// Extensions the project's code was compiled for, from the compiler's predefined macros
/// (__AVX2__, __FMA__, __AVX512F__, …), spelled as __builtin_cpu_supports spells them;
/// kCompiledInstructionSetCount entries (instruction_sets_compiled.cpp).
extern const char* const kCompiledInstructionSets[];
extern const std::size_t kCompiledInstructionSetCount;
/// How the build chose them: "native (-march=native)" or "portable (…)".
extern const char* const kCompiledTarget;

/// Whether this CPU has extension `name`; false for a name the check does not know.
bool cpu_has_instruction_set(const char* name);
/// Whether cpu_has_instruction_set can check extension `name`.
bool instruction_set_known(const char* name);

/// When `cpu_has` lacks some of the `count` extensions `required`, writes the refusal to start,
/// naming them, into `message` (`size` bytes, always terminated) and returns how many are missing;
/// returns 0 and writes nothing when none is.
std::size_t describe_missing_instruction_sets(const char* const* required, std::size_t count,
                                              bool (*cpu_has)(const char*), char* message, std::size_t size);

/// Ends the process (rc 1, the message on stderr) when this CPU lacks an extension the build was
/// compiled for. Runs as an early constructor, before any other initialisation, and again first
/// thing in main. The environment variable TRIAX_ASSUME_CPU_LACKS=avx2,fma makes it treat those
/// extensions as missing (to test the refusal on a CPU that has them).
void require_compiled_instruction_sets();

}  // namespace triax::cli
