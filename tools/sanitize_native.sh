#!/usr/bin/env bash
# The runtime and its binding under AddressSanitizer and UndefinedBehaviorSanitizer: rvmon/kernel/_binding.c
# with runtime/rvmon_rt.c is rebuilt instrumented over the installed module (saved first and put back on exit), and the tests
# that exercise it run against it (on the suite's workers, whose reports reach this log too). Any sanitizer
# report or failed test fails the run.
# (allocator_may_return_null: damaged recordings make their readers ask for absurd sizes, which Python
# turns into a MemoryError; that is the readers' business, not a fault.)
set -euo pipefail
cd "$(dirname "$0")/.."
build="$(mktemp -d)"
ext="$(python -c 'import sysconfig; print(sysconfig.get_config_var("EXT_SUFFIX"))')"
include="$(python -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
installed="$(python -c 'import rvmon.kernel._kernel as m; print(m.__file__)')"
cp "$installed" "$build/saved$ext"
restore() { cp "$build/saved$ext" "$installed"; rm -rf "$build"; }
trap restore EXIT
${CC:-cc} -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -ffp-contract=off \
  -fPIC -shared -std=c11 -Wall -I"$include" src/rvmon/kernel/_binding.c src/rvmon/kernel/runtime/rvmon_rt.c -o "$installed" -lm
preload="$(${CC:-cc} -print-file-name=libasan.so) $(${CC:-cc} -print-file-name=libubsan.so)"
ASAN_OPTIONS=detect_leaks=0:allocator_may_return_null=1:abort_on_error=0 UBSAN_OPTIONS=print_stacktrace=1 LD_PRELOAD="$preload" \
  python -m pytest -q -s -p no:cacheprovider -p no:faulthandler \
  tests/test_native.py tests/test_matching_paths.py tests/test_camera.py tests/test_alignment.py tests/test_back_to_back.py \
  tests/test_hardened_events.py tests/test_json_structure.py 2>&1 | tee "$build/log" | tail -3
if grep -qE "runtime error|ERROR: AddressSanitizer" "$build/log"; then
  grep -E -A12 "runtime error|ERROR: AddressSanitizer" "$build/log" | head -40
  echo "sanitize_native: sanitizer reports above" >&2
  exit 1
fi
grep -qE "[0-9]+ passed" "$build/log" && ! grep -qE "[0-9]+ (failed|error)" "$build/log"
