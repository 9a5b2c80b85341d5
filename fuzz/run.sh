#!/bin/sh
# Bounded libFuzzer runs of aerloc's untrusted-input paths (docs/reliability.md). Not part of
# `make test` (CI has no clang); `make fuzz` runs it, and each finding has a regression test that is.
#
#   fuzz/run.sh [SECONDS] [TARGET...]     default: 60 s each, targets grid_load image_message lcm_log
#   AERLOC_FUZZ_BUILD=DIR                 build directory (default out/build-fuzz)
#
# Needs clang-14 + libclang-rt-14-dev (Debian 12; clang-19 / libclang-rt-19-dev on 13):
#   apt-get install clang-14 libclang-rt-14-dev
# Builds out/build-fuzz (ASan + UBSan + libFuzzer), fuzzes from the committed seed corpus
# fuzz/corpus/<kind> into a working corpus out/fuzz/<target>/ (the repository's stays small),
# writes crashes to out/fuzz/artifacts/ and exits non-zero if any target found one.
set -eu
cd "$(dirname "$0")/.."
seconds=${1:-60}
[ $# -gt 0 ] && shift
targets=${*:-"grid_load image_message lcm_log"}
CC=${CC:-clang-14}
CXX=${CXX:-clang++-14}
build=${AERLOC_FUZZ_BUILD:-out/build-fuzz}
if [ ! -f "$build/CMakeCache.txt" ]; then
  CC=$CC CXX=$CXX cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DAERLOC_FUZZ=ON \
    -DAERLOC_BUILD_TESTS=OFF >/dev/null
fi
for t in $targets; do
  nice cmake --build "$build" -j1 --target "fuzz_$t" >/dev/null
done
mkdir -p out/fuzz/artifacts
status=0
for t in $targets; do
  case $t in grid_load) kind=grid ;; image_message*) kind=image ;; *) kind=$t ;; esac
  work=out/fuzz/$t
  mkdir -p "$work"
  echo "== fuzz_$t for ${seconds}s (seed corpus fuzz/corpus/$kind, working corpus $work)"
  # One job, bounded memory: a message that makes the decoder allocate > 512 MB is a finding.
  if ! nice "$build/fuzz_$t" -max_total_time="$seconds" -rss_limit_mb=1024 -malloc_limit_mb=512 \
      -timeout=10 -print_final_stats=1 -artifact_prefix=out/fuzz/artifacts/"$t"- \
      "$work" "fuzz/corpus/$kind" 2>out/fuzz/"$t".log; then
    status=1
    echo "   FOUND something: see out/fuzz/$t.log and out/fuzz/artifacts/"
  fi
  grep -E "^stat::(number_of_executed_units|peak_rss_mb)|^#[0-9]+ +DONE|SUMMARY|ERROR" out/fuzz/"$t".log | tail -5
  echo "   corpus entries: $(ls "$work" | wc -l)"
done
exit $status
