#!/usr/bin/env bash
# Sanitizer and fuzzing pass (memory errors and undefined behaviour under the suite, and
# the input parsers fuzzed), called by .ci/run after the normal suite.
#   1. build-asan/: the whole project with -DCLOUDBAKE_SANITIZE=ON (ASan + UBSan,
#      no recovery), then the whole CTest suite there.
#   2. build-fuzz/: the libFuzzer targets with clang, each run for a bounded time on a
#      copy of its seed corpus (tests/fuzz/corpus/<target>), with memory and per-input
#      time limits. Any crash, leak, timeout or out-of-memory fails the script; the
#      input that caused it is left in build-fuzz/artifacts/<target>/ — commit it under
#      tests/fuzz/regressions/<target>/ so CTest replays it.
# Environment:
#   FUZZ_SECONDS (default 30)        time per fuzz target: at the targets' rates on two cores
#                                    under ASan (json ~5,000/s, mesh ~3,800/s, input ~3,400/s,
#                                    vdb ~1,700/s) 50,000 to 160,000 inputs each, mutated from
#                                    a corpus whose replay CTest already runs; 60 s doubled that
#                                    for two more minutes of CI.
#   SANITIZE_CC / SANITIZE_CXX       compiler for build-asan (default clang / clang++)
#   SANITIZE_CTEST_EXCLUDE           ctest -E regex (default: the Blender/POV-Ray checks,
#                                    which exercise third-party renderers, not our code, and
#                                    the physical model's accuracy matrix but its four cubes:
#                                    the same code on bigger clouds, minutes under ASan; and
#                                    the format's schema-driven property and variant runs,
#                                    hundreds of processes over the parser that fuzz_json and
#                                    fuzz_input drive under the same sanitizers below; and
#                                    the connectivity of every example's variations at full
#                                    resolution, a property of the cloud model that the
#                                    release suite checks, two minutes of bakes under ASan
#                                    whose code Baker.* and bake_cli_* run here already)
#   SANITIZE_SKIP_SUITE=1 / SANITIZE_SKIP_FUZZ=1   run only one half
#   CLOUDBAKE_JOBS (default 2)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root"
jobs="${CLOUDBAKE_JOBS:-2}"
fuzz_seconds="${FUZZ_SECONDS:-30}"
cc="${SANITIZE_CC:-clang}"
cxx="${SANITIZE_CXX:-clang++}"
exclude="${SANITIZE_CTEST_EXCLUDE:-crosscheck|blender|povray|physical_matrix\.[a-bd-z]|physical_matrix\.congestus|format\.property|format\.invalid_variants|ConnectedVariation\.BakedVariationsAreOneBody|ConnectedVariation\.TheReadmeStripsAreOneBodyAtFullResolution}"

# halt on the first UB report, print stacks; leaks are errors.
# intercept_tls_get_addr=0: clang 14's runtime (Debian bookworm's clang) reads the 16 bytes
# before a dynamically allocated thread-local block as a glibc 2.19 header {size, start};
# on glibc 2.36 they are ASan's own chunk header, and when the block starts 16 bytes into a
# page (about one heap layout in 128) LeakSanitizer scans from a bogus address at exit and
# its tracer dies ("Tracer caught signal 11: addr=0x2230", in ScanRangeForPointers;
# google/sanitizers#1322, fixed in LLVM 17). cloudrender's EXR module brings in libraries
# with such blocks (liblog4cplus through OpenImageIO). Reproduced 10 of 10 with a fixed
# layout, 0 of 10 with the option; heap blocks referenced only from thread-local storage are
# still found (no false leaks).
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1:intercept_tls_get_addr=0}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

stamp() { date +%s; }
# clang only: skip third-party header code that trips UBSan on purpose (see the file).
ignorelist() {
  case "$1" in
    *clang*) echo "-fsanitize-ignorelist=$root/tests/fuzz/ubsan_ignorelist.txt" ;;
    *) echo "" ;;
  esac
}
# ccache, when there is one, for both builds (they are rebuilt from scratch otherwise).
launcher=()
if command -v ccache >/dev/null 2>&1; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache); fi
t0=$(stamp)

if [ "${SANITIZE_SKIP_SUITE:-0}" != 1 ]; then
  echo "== sanitize: configure + build build-asan ($cxx, ASan+UBSan)"
  CC="$cc" CXX="$cxx" cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCLOUDBAKE_SANITIZE=ON -DCMAKE_CXX_FLAGS="$(ignorelist "$cxx")" "${launcher[@]}" >/dev/null
  cmake --build build-asan -j "$jobs"
  t1=$(stamp)
  echo "== sanitize: build took $((t1 - t0)) s; running ctest (excluding: $exclude)"
  ctest --test-dir build-asan --output-on-failure -j "$jobs" -E "$exclude" --timeout 900
  t2=$(stamp)
  echo "== sanitize: suite took $((t2 - t1)) s"
fi

if [ "${SANITIZE_SKIP_FUZZ:-0}" != 1 ]; then
  t3=$(stamp)
  echo "== fuzz: configure + build build-fuzz (clang, libFuzzer)"
  CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCLOUDBAKE_FUZZ=ON -DCLOUDBAKE_SANITIZE=ON -DCLOUDBAKE_BUILD_TESTS=OFF \
    -DCMAKE_CXX_FLAGS="$(ignorelist clang++)" "${launcher[@]}" >/dev/null
  targets=()
  # List once into a variable: `ninja ... | grep -q` under pipefail fails when grep's early
  # exit gives ninja a SIGPIPE, which silently dropped targets.
  known=$(ninja -C build-fuzz -t targets all 2>/dev/null || true)
  for t in fuzz_json fuzz_input fuzz_mesh fuzz_vdb; do
    if grep -q "^$t:" <<<"$known"; then targets+=("$t"); fi
  done
  if [ ${#targets[@]} -eq 0 ]; then
    echo "fuzz: no fuzz targets configured" >&2
    exit 1
  fi
  cmake --build build-fuzz -j "$jobs" --target "${targets[@]}"
  t4=$(stamp)
  echo "== fuzz: build took $((t4 - t3)) s"
  failed=0
  summary=()
  for t in "${targets[@]}"; do
    corpus_src="tests/fuzz/corpus/${t#fuzz_}"
    work="build-fuzz/corpus/$t"
    art="build-fuzz/artifacts/$t"
    rm -rf "$art"
    mkdir -p "$work" "$art"
    [ -d "$corpus_src" ] && cp -n "$corpus_src"/* "$work"/ 2>/dev/null || true
    dict=()
    if [ -f "tests/fuzz/${t#fuzz_}.dict" ]; then dict=(-dict="$root/tests/fuzz/${t#fuzz_}.dict"); fi
    log="build-fuzz/$t.log"
    echo "== fuzz: $t for ${fuzz_seconds} s (log $log)"
    set +e
    # -fork=0: one process; limits: 2 GiB RSS, 2 GiB single malloc, 10 s per input.
    (cd build-fuzz && ./tests/fuzz/$t "${dict[@]}" \
        -max_total_time="$fuzz_seconds" -rss_limit_mb=2048 -malloc_limit_mb=2048 -timeout=10 \
        -max_len=65536 -print_final_stats=1 -artifact_prefix="$root/$art/" \
        "$root/$work") >"$log" 2>&1
    rc=$?
    set -e
    execs=$(grep -E '^stat::number_of_executed_units' "$log" | awk '{print $2}' | tail -1)
    rate=$(grep -E '^stat::average_exec_per_sec' "$log" | awk '{print $2}' | tail -1)
    crashes=$(find "$art" -type f | wc -l)
    summary+=("$t: ${execs:-?} executions (${rate:-?}/s), exit $rc, $crashes crash/timeout/oom inputs in $art")
    if [ $rc -ne 0 ] || [ "$crashes" -ne 0 ]; then
      failed=1
      echo "fuzz: $t FAILED (exit $rc); last lines of $log:" >&2
      tail -40 "$log" >&2
    fi
  done
  echo "== fuzz summary"
  printf '  %s\n' "${summary[@]}"
  t5=$(stamp)
  echo "== fuzz: took $((t5 - t3)) s"
  [ $failed -eq 0 ] || exit 1
fi
echo "== sanitize.sh: done in $(($(stamp) - t0)) s"
