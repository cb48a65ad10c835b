#!/usr/bin/env bash
# Builds the library and tests/test_determinism.cpp with g++ and with clang++ at the same flags,
# runs the "reference hash" test case of each, and compares the hashes they print: the same
# source and input must give bit-identical triangulations, maps, frames and deformations
# whichever compiler built them. Exit status 0 when they agree, 1 when they differ, 2 when a
# compiler is missing or a build fails.
#
#   tests/compare_compilers.sh                 # -std=c++17 -O2
#   FLAGS="-std=c++17 -O3" tests/compare_compilers.sh
set -euo pipefail
cd "$(dirname "$0")/.."

flags=${FLAGS:--std=c++17 -O2}
out=${BUILD:-build}/compare
mkdir -p "$out"
printf '#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN\n#include "doctest.h"\n' > "$out/main.cpp"

declare -A hashes
for cxx in g++ clang++; do
    if ! command -v "$cxx" >/dev/null 2>&1; then
        echo "compare_compilers: $cxx not found" >&2
        exit 2
    fi
    echo "+ $cxx $flags: build"
    $cxx $flags -c morph.cpp -o "$out/morph-$cxx.o" || exit 2
    $cxx $flags -I. -isystem /usr/include/doctest "$out/main.cpp" tests/test_determinism.cpp "$out/morph-$cxx.o" \
        -o "$out/determinism-$cxx" -lpthread -lm || exit 2
    line=$("$out/determinism-$cxx" -tc='determinism: reference hash' | grep '^determinism-hash' || true)
    if [ -z "$line" ]; then
        echo "compare_compilers: the $cxx build printed no hash" >&2
        exit 2
    fi
    echo "  $cxx: $line"
    hashes[$cxx]=$line
done

if [ "${hashes[g++]}" = "${hashes[clang++]}" ]; then
    echo "compare_compilers: g++ and clang++ builds agree ($flags)"
    exit 0
fi
echo "compare_compilers: g++ and clang++ builds DIFFER ($flags)" >&2
for key in cdt map render deform; do
    a=$(echo "${hashes[g++]}" | grep -o "$key=[0-9a-f]*")
    b=$(echo "${hashes[clang++]}" | grep -o "$key=[0-9a-f]*")
    [ "$a" = "$b" ] || echo "  $key: g++ $a, clang++ $b" >&2
done
exit 1
