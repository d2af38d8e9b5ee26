cmake_minimum_required(VERSION 3.25)
project(triax VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(TRIAX_NATIVE "Optimise for the build machine's CPU (-march=native)" ON)
# With TRIAX_NATIVE=OFF: the CPU the build is for, as -march takes it (the `portable` preset:
# x86-64-v3, i.e. AVX2 and FMA; empty: the compiler's default or CMAKE_CXX_FLAGS). docs/cluster.md.
set(TRIAX_PORTABLE_ARCH "" CACHE STRING "-march of a build with TRIAX_NATIVE=OFF (e.g. x86-64-v3)")
option(TRIAX_SANITIZE "Build with address and undefined-behaviour sanitizers" OFF)
option(TRIAX_BENCHMARKS "Build the Google Benchmark micro-benchmarks" ON)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(SQLite3 REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C CXX)
find_package(TBB REQUIRED)
find_package(Threads REQUIRED)
find_package(fmt REQUIRED)
find_package(tomlplusplus QUIET)
if(NOT tomlplusplus_FOUND)
  find_package(PkgConfig REQUIRED)
  pkg_check_modules(TOMLPLUSPLUS REQUIRED IMPORTED_TARGET tomlplusplus)
  add_library(tomlplusplus::tomlplusplus ALIAS PkgConfig::TOMLPLUSPLUS)
endif()

# Flags shared by every target of the project, kept on an interface target (no global flag editing).
add_library(triax_flags INTERFACE)
target_compile_options(triax_flags INTERFACE -Wall -Wextra -Wpedantic
  # sqrt never sets errno here: lets the compiler emit the bare instruction in the contact kernels.
  -fno-math-errno
  # GCC 12 reports its own AVX-512 intrinsics (_mm512_undefined_*) as maybe uninitialized when they
  # are inlined into the SIMD kernels (GCC bug 105593, fixed in GCC 13).
  $<$<AND:$<CXX_COMPILER_ID:GNU>,$<VERSION_LESS:$<CXX_COMPILER_VERSION>,13>>:-Wno-maybe-uninitialized>)
if(TRIAX_NATIVE)
  target_compile_options(triax_flags INTERFACE -march=native)
  set(TRIAX_COMPILED_TARGET "native (-march=native: the CPU of the building machine)")
elseif(TRIAX_PORTABLE_ARCH)
  target_compile_options(triax_flags INTERFACE -march=${TRIAX_PORTABLE_ARCH} -mtune=generic)
  set(TRIAX_COMPILED_TARGET "portable (-march=${TRIAX_PORTABLE_ARCH})")
else()
  # (no quotes in the text: it becomes a compile definition)
  string(REGEX REPLACE "[\"'\\]" "" flags "${CMAKE_CXX_FLAGS}")
  set(TRIAX_COMPILED_TARGET "portable (the default CPU of the compiler, CMAKE_CXX_FLAGS = ${flags})")
endif()
if(TRIAX_SANITIZE)
  target_compile_options(triax_flags INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer)
  target_link_options(triax_flags INTERFACE -fsanitize=address,undefined)
endif()

add_subdirectory(engine)
add_subdirectory(orchestrator)

include(CTest)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
