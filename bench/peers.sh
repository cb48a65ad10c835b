#!/bin/sh
# Runs morph's triangulation benchmarks and CGAL's (the peer programs of ../shared/peers) in
# one go, alternating, so both sides see the same minutes of a shared, noisy machine.
#
#   sh bench/peers.sh [ROUNDS]        (make bench-peers)
#
# Needs CGAL's headers (Debian: libcgal-dev) and the peer programs' folder, PEERS (default
# ../shared/peers). Prints morph's `bench name=dt|cdt ...` lines and, for each, a `peer
# name=cgal_dt|cgal_cdt size=N median_ms=M` line; the ratio is what to read. ROUNDS (default 2)
# alternations; each takes about a minute.
set -eu
cd "$(dirname "$0")/.."
PEERS=${PEERS:-../shared/peers}
ROUNDS=${1:-2}
BUILD=${BUILD:-build}
if [ ! -f "$PEERS/cdt_bench.cpp" ]; then
    echo "bench/peers.sh: no $PEERS/cdt_bench.cpp (set PEERS to the peer programs' folder)" >&2
    exit 1
fi
if [ ! -d /usr/include/CGAL ]; then
    echo "bench/peers.sh: CGAL headers not found (install libcgal-dev)" >&2
    exit 1
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp "$PEERS/cdt_bench.cpp" "$PEERS/bench.hpp" "$work/"
${CXX:-g++} -std=c++17 -O3 -DNDEBUG -frounding-math "$work/cdt_bench.cpp" -o "$work/cdt_bench" -lgmp -lmpfr
make --no-print-directory "$BUILD/bench/bench" >/dev/null
pin=""
if command -v taskset >/dev/null 2>&1; then pin="taskset -c 0"; fi
r=1
while [ "$r" -le "$ROUNDS" ]; do
    echo "# round $r of $ROUNDS"
    MORPH_BENCH_ONLY=dt,cdt $pin "$BUILD/bench/bench" | grep '^bench name=\(dt\|cdt\) '
    $pin "$work/cdt_bench" --only=dt_range,cdt_range 1000 10000 100000 1000000 |
        sed -n 's/^\(dt\|cdt\)_range_N\([0-9]*\)_total_ms=\([0-9.]*\)$/peer name=cgal_\1 size=\2 median_ms=\3/p'
    r=$((r + 1))
done
