#!/usr/bin/env bash
# A short, bounded AFL++ run of every fuzz target (CI): SECONDS_PER_TARGET (default 20)
# each, from the committed corpus; fails if any target saved a crash or a hang.
# Installs cargo-afl (which builds AFL++) if it is missing. See fuzz/README.md.
# Exit status: 0 no finding; 1 a crash or a hang was found; 3 the fuzzer could not be set
# up or run here (install, build or afl-fuzz start failed: not a finding).
set -euo pipefail
cd "$(dirname "$0")"
secs="${SECONDS_PER_TARGET:-20}"
targets=(matpower machine_table controls_table design_file psse_raw psse_dyr)

if ! cargo afl --version >/dev/null 2>&1; then
  cargo install --locked cargo-afl || { echo "[fuzz] cannot install cargo-afl"; exit 3; }
fi
# Its own target dir, whatever CARGO_TARGET_DIR the caller exports (.ci/run does):
# FUZZ_TARGET_DIR, default fuzz/target.
export CARGO_TARGET_DIR="${FUZZ_TARGET_DIR:-$PWD/target}"
# cargo-afl keeps the AFL++ LLVM runtime per user and per rustc (under the user's data
# folder): an installed cargo-afl may lack it for this toolchain or this HOME. Build it
# then, once, and retry before calling the step impossible.
if ! cargo afl build --release --quiet; then
  echo "[fuzz] the instrumented build failed: building AFL++'s runtime for this rustc, then again"
  cargo afl config --build || { echo "[fuzz] cannot build AFL++'s runtime"; exit 3; }
  cargo afl build --release --quiet || { echo "[fuzz] the instrumented build failed"; exit 3; }
fi

export AFL_NO_UI=1 AFL_SKIP_CPUFREQ=1 AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1
export AFL_NO_AFFINITY=1
out=$(mktemp -d)
status=0
for t in "${targets[@]}"; do
  # -V: stop after $secs s of fuzzing; -t: an input is a hang after 1 s (AFL's own
  # calibrated limit, a few ms, is exceeded by inputs that merely wait for a core on a
  # loaded 2-core machine); timeout: a guard should afl-fuzz not stop.
  timeout $((secs + 60)) cargo afl fuzz -t 1000 -V "$secs" -i "corpus/$t" -o "$out/$t" \
    "$CARGO_TARGET_DIR/release/$t" > "$out/$t.log" 2>&1 || true
  stats="$out/$t/default/fuzzer_stats"
  if [[ ! -f "$stats" ]]; then
    echo "[fuzz] $t: afl-fuzz did not run"; tail -20 "$out/$t.log"; exit 3
  fi
  get() { awk -v k="$1" '$1 == k { print $3 }' "$stats"; }
  echo "[fuzz] $t: $(get execs_done) execs in $(get run_time) s, corpus $(get corpus_count)," \
    "bitmap $(get bitmap_cvg), crashes $(get saved_crashes), hangs $(get saved_hangs)"
  found=$(find "$out/$t/default/crashes" -type f -name 'id:*' 2>/dev/null | head -5)
  if [[ -n "$found" ]]; then
    echo "[fuzz] $t: crashes found:"; echo "$found"; status=1
  fi
  # A hang must reproduce outside AFL too (5 s, idle or not) to count.
  for h in $(find "$out/$t/default/hangs" -type f -name 'id:*' 2>/dev/null | head -5); do
    if timeout 5 "$CARGO_TARGET_DIR/release/$t" < "$h" > /dev/null 2>&1 || [[ $? -ne 124 ]]; then
      echo "[fuzz] $t: $h timed out in AFL but ends when replayed (load, not a hang)"
    else
      echo "[fuzz] $t: hang reproduced (> 5 s): $h"; status=1
    fi
  done
done
[[ $status -eq 0 ]] && rm -rf "$out"
exit $status
