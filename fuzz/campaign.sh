#!/usr/bin/env bash
# Runs fuzz targets one after another for a fixed number of executions each (or at most
# FUZZ_MAX_TIME seconds each, when set), under `nice -n 19` (the fuzzer takes idle CPU only
# on a shared machine), and keeps libFuzzer's final statistics.
# Usage: fuzz/campaign.sh RUNS TARGET...
# New inputs go to a scratch corpus (FUZZ_WORK, default /tmp/cafm-fuzz), which a later run
# resumes from; the committed seed corpus in fuzz/corpus is read, never written. Crashes land
# in fuzz/artifacts/. Each run's log is kept as FUZZ_WORK/logs/TARGET-DATE.log.
set -u
cd "$(dirname "$0")"
runs=$1
shift
work=${FUZZ_WORK:-/tmp/cafm-fuzz}

# Longest input per target. Header-driven formats need only a header and a little data to
# reach every check: a CSV header and a few rows (its readers work line by line, so a longer
# file only repeats rows), a `.npy` header and a tiny release's data (the largest seed is
# 320 bytes). The others keep 64 KiB: meshes and scheme files are bodies whose size is the
# point, and the `.cat` reader's own cap is 64 KiB.
max_len() {
    case $1 in
        csv | cafm15) echo 4096 ;;
        npy) echo 2048 ;;
        *) echo 65536 ;;
    esac
}

# Build flags and libFuzzer options per target. `csv`, `cafm15` and `npy` spend most of an
# execution in fixed setup inside their dependencies (csv-core builds its DFA, 10 states ×
# 256 bytes, for every reader; npyz parses each header with a pest grammar), and with
# trace-compares every comparison there calls into libFuzzer: profiled, that was two thirds
# of the time. They are built without it (in their own target folder, so the other targets
# keep their build), and a dictionary gives the tokens those comparisons would have found.
build_flags() {
    case $1 in
        csv | cafm15 | npy) echo "--no-trace-compares --target-dir target/ntc" ;;
    esac
}
dict() {
    if [ -f "dicts/$1.dict" ]; then echo "-dict=dicts/$1.dict"; fi
}

for t in "$@"; do
    mkdir -p "$work/$t" "$work/logs"
    log="$work/logs/$t-$(date -u +%Y%m%dT%H%M%S).log"
    # shellcheck disable=SC2046 # the flags are words
    nice -n 19 cargo +nightly fuzz run -s none -O $(build_flags "$t") "$t" "$work/$t" "corpus/$t" -- \
        -runs="$runs" -max_len="$(max_len "$t")" $(dict "$t") -rss_limit_mb=2048 -timeout=10 \
        -max_total_time="${FUZZ_MAX_TIME:-0}" -print_final_stats=1 >"$log" 2>&1
    echo "$t: exit $? ($log)" >>"$work/logs/summary.txt"
done
