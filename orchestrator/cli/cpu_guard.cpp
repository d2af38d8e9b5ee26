// The start-up check that this CPU has the instruction-set extensions the build was compiled for.
// This file alone is compiled for the baseline x86-64 (orchestrator/CMakeLists.txt), and it uses
// only C library calls and its own static functions, no inline C++ library code: it runs before
// anything compiled for AVX2 or AVX-512 could run (an illegal instruction would kill the process
// with SIGILL and no word of why).
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "orchestrator/cli/instruction_sets.h"

namespace triax::cli {
namespace {

struct Checked {
  const char* name;
  bool (*present)();
};

#if defined(__x86_64__) || defined(__i386__)
// __builtin_cpu_supports takes a string literal: one small function per extension.
#define TRIAX_CHECKED(feature)                                   \
  {                                                              \
    feature, [] { return __builtin_cpu_supports(feature) != 0; } \
  }
const Checked kChecked[] = {
    TRIAX_CHECKED("sse3"),        TRIAX_CHECKED("ssse3"),        TRIAX_CHECKED("sse4.1"),
    TRIAX_CHECKED("sse4.2"),      TRIAX_CHECKED("sse4a"),        TRIAX_CHECKED("popcnt"),
    TRIAX_CHECKED("aes"),         TRIAX_CHECKED("pclmul"),       TRIAX_CHECKED("avx"),
    TRIAX_CHECKED("avx2"),        TRIAX_CHECKED("fma"),          TRIAX_CHECKED("f16c"),
    TRIAX_CHECKED("bmi"),         TRIAX_CHECKED("bmi2"),         TRIAX_CHECKED("lzcnt"),
    TRIAX_CHECKED("movbe"),       TRIAX_CHECKED("avx512f"),      TRIAX_CHECKED("avx512vl"),
    TRIAX_CHECKED("avx512bw"),    TRIAX_CHECKED("avx512dq"),     TRIAX_CHECKED("avx512cd"),
    TRIAX_CHECKED("avx512vbmi"),  TRIAX_CHECKED("avx512ifma"),   TRIAX_CHECKED("avx512vnni"),
    TRIAX_CHECKED("avx512vbmi2"), TRIAX_CHECKED("avx512bitalg"), TRIAX_CHECKED("avx512vpopcntdq"),
    TRIAX_CHECKED("avx512bf16"),
};
#undef TRIAX_CHECKED
#else
// Other architectures: the build names no x86 extension, and none is checked.
bool never() { return false; }
const Checked kChecked[] = {{"", never}};
#endif

/// Whether `name` is one of the comma-separated names in `list`.
bool listed(const char* list, const char* name) {
  const std::size_t length = std::strlen(name);
  for (const char* at = list; *at != '\0';) {
    const char* end = std::strchr(at, ',');
    const std::size_t item = end ? static_cast<std::size_t>(end - at) : std::strlen(at);
    if (item == length && std::strncmp(at, name, length) == 0) return true;
    if (!end) break;
    at = end + 1;
  }
  return false;
}

/// The CPU as the check sees it: the real one, less what TRIAX_ASSUME_CPU_LACKS names.
bool cpu_has_unless_assumed_missing(const char* name) {
  const char* assumed_missing = std::getenv("TRIAX_ASSUME_CPU_LACKS");
  if (assumed_missing && listed(assumed_missing, name)) return false;
  return cpu_has_instruction_set(name);
}

/// Appends `text` to the terminated string in `message` (`size` bytes), cutting it if it is full.
void append(char* message, std::size_t size, const char* text) {
  const std::size_t used = std::strlen(message);
  if (used + 1 >= size) return;
  std::strncat(message, text, size - used - 1);
}

// Before every constructor of default priority, i.e. before any static initialisation of the
// project's code, which may use the extensions.
__attribute__((constructor(101))) void check_at_start() { require_compiled_instruction_sets(); }

}  // namespace

bool instruction_set_known(const char* name) {
  for (const Checked& checked : kChecked)
    if (checked.name[0] != '\0' && std::strcmp(checked.name, name) == 0) return true;
  return false;
}

bool cpu_has_instruction_set(const char* name) {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_cpu_init();  // needed when called from a constructor, harmless after
#endif
  for (const Checked& checked : kChecked)
    if (checked.name[0] != '\0' && std::strcmp(checked.name, name) == 0) return checked.present();
  return false;
}

std::size_t describe_missing_instruction_sets(const char* const* required, std::size_t count,
                                              bool (*cpu_has)(const char*), char* message, std::size_t size) {
  if (size == 0) return 0;
  message[0] = '\0';
  std::size_t missing = 0;
  char names[512] = "";
  for (std::size_t k = 0; k < count; ++k) {
    if (cpu_has(required[k])) continue;
    if (missing++ > 0) append(names, sizeof names, ", ");
    append(names, sizeof names, required[k]);
  }
  if (missing == 0) return 0;
  append(message, size, "triax: this CPU lacks the instruction-set extension");
  append(message, size, missing == 1 ? " " : "s ");
  append(message, size, names);
  append(message, size, " that this build of triax was compiled for (");
  append(message, size, kCompiledTarget);
  append(message, size,
         "), so it cannot run here. Build triax on a machine of this kind, or use the portable build "
         "(cmake --preset portable, docs/cluster.md) for a cluster whose nodes differ from the build machine.\n");
  return missing;
}

void require_compiled_instruction_sets() {
  char message[2048];
  if (describe_missing_instruction_sets(kCompiledInstructionSets, kCompiledInstructionSetCount,
                                        cpu_has_unless_assumed_missing, message, sizeof message) == 0)
    return;
  std::fputs(message, stderr);
  std::_Exit(1);
}

}  // namespace triax::cli
