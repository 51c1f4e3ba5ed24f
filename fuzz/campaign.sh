#!/usr/bin/env bash
# Runs fuzz targets one after another for a fixed number of executions each (or at most
# FUZZ_MAX_TIME seconds each, when set) and keeps
# libFuzzer's final statistics. Usage: fuzz/campaign.sh RUNS TARGET...
# New inputs go to a scratch corpus (FUZZ_WORK, default /tmp/cafm-fuzz); the committed
# seed corpus in fuzz/corpus is read, never written. Crashes land in fuzz/artifacts/.
set -u
cd "$(dirname "$0")"
runs=$1
shift
work=${FUZZ_WORK:-/tmp/cafm-fuzz}
for t in "$@"; do
    mkdir -p "$work/$t" "$work/logs"
    cargo +nightly fuzz run -s none -O "$t" "$work/$t" "corpus/$t" -- \
        -runs="$runs" -max_len=65536 -rss_limit_mb=2048 -timeout=10 \
        -max_total_time="${FUZZ_MAX_TIME:-0}" -print_final_stats=1 >"$work/logs/$t.log" 2>&1
    echo "$t: exit $?" >>"$work/logs/summary.txt"
done
