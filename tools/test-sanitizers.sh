#!/usr/bin/env bash
# The whole test suite again, built with AddressSanitizer + UndefinedBehaviorSanitizer, into
# build-asan/ (or $DYNAVIG_ASAN_BUILD_DIR). Any finding aborts its test (-fno-sanitize-recover=all), so a
# green run means zero findings. -O1 keeps ASan's stack traces exact and the suite fast enough; NDEBUG is
# left undefined so Eigen's and the standard library's assertions run too. Clang by default, as the fuzzers are,
# with line tables only (-gline-tables-only: file:line in every report): measured 2026-12-20, the build took
# 33 CPU-minutes (its largest translation unit, test_system, 5 min and 4.8 GB); GCC with -g took more than
# 35 min and 14.7 GB for test_system alone, too much for the CI's 90 minutes. DYNAVIG_ASAN_CXX=g++ builds with
# GCC and -g.
# Not run here, with the reason:
#   firmware_profile_*  a compile of the core with -fno-exceptions -fno-rtti (flags of its own), no sanitizer
#   aarch64_*           cross-built and run under qemu-aarch64, which cannot host ASan's shadow memory
#   install_consumer    checks packaging (install + find_package), the same code as the unit tests
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
build_dir=${DYNAVIG_ASAN_BUILD_DIR:-$root/build-asan}
jobs=${DYNAVIG_JOBS:-$(nproc)}
"$root/tools/setup.sh" all
cxx=${DYNAVIG_ASAN_CXX:-clang++}
debug=-g
if [[ $($cxx --version) == *clang* ]]; then debug=-gline-tables-only; fi
flags="-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer"
cmake -S "$root" -B "$build_dir" -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 $debug" \
  -DCMAKE_CXX_FLAGS="$flags" -DCMAKE_EXE_LINKER_FLAGS="-fsanitize=address,undefined" \
  -DDYNAVIG_BUILD_BENCHMARKS=OFF >/dev/null
cmake --build "$build_dir" -j"$jobs" --target dynavig_tests  # the tests and the binaries they run, no examples
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
cd "$build_dir"
ctest --output-on-failure -j"$jobs" -E '^(firmware_profile_|aarch64_|install_consumer$)'
