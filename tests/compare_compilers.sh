#!/usr/bin/env bash
# Builds the library and tests/test_determinism.cpp several ways at the same flags (g++, clang++,
# both with -march=native, which lets a compiler fuse multiply-adds unless the source stops it,
# and g++ without its AVX-512 path, without AVX2 and without any SIMD), runs the "reference hash"
# test case of each, and compares the hashes they print: the same source and input must give bit-identical
# triangulations, maps, frames and deformations whichever compiler built them and whichever
# colour path the CPU takes. Exit status 0 when they agree, 1 when they differ, 2 when a build
# fails or no build could be made. A missing compiler is skipped with a note.
#
#   tests/compare_compilers.sh                 # -std=c++17 -O2
#   FLAGS="-std=c++17 -O3" tests/compare_compilers.sh
#   VARIANTS="g++ g++:-DMORPH_NO_SIMD" tests/compare_compilers.sh
set -euo pipefail
cd "$(dirname "$0")/.."

flags=${FLAGS:--std=c++17 -O2}
variants=${VARIANTS:-g++ clang++ g++:-march=native clang++:-march=native g++:-DMORPH_NO_AVX512 g++:-DMORPH_NO_AVX2 g++:-DMORPH_NO_SIMD}
out=${BUILD:-build}/compare
mkdir -p "$out"
printf '#define DOCTEST_CONFIG_IMPLEMENT_WITH_MAIN\n#include "doctest.h"\n' > "$out/main.cpp"

names=()
declare -A hashes
for v in $variants; do
    cxx=${v%%:*}
    extra=""
    [ "$v" != "$cxx" ] && extra=${v#*:}
    if ! command -v "$cxx" >/dev/null 2>&1; then
        echo "compare_compilers: $cxx not found, skipping $v"
        continue
    fi
    tag=$(echo "$cxx$extra" | tr -c 'A-Za-z0-9+\n' '_')
    echo "+ $cxx $flags $extra: build"
    $cxx $flags $extra -c morph.cpp -o "$out/morph-$tag.o" || exit 2
    $cxx $flags -I. -isystem /usr/include/doctest "$out/main.cpp" tests/test_determinism.cpp "$out/morph-$tag.o" \
        -o "$out/determinism-$tag" -lpthread -lm || exit 2
    line=$("$out/determinism-$tag" -tc='determinism: reference hash' | grep '^determinism-hash' || true)
    if [ -z "$line" ]; then
        echo "compare_compilers: the $v build printed no hash" >&2
        exit 2
    fi
    echo "  $v: $line"
    names+=("$v")
    hashes[$v]=$line
done

if [ ${#names[@]} -eq 0 ]; then
    echo "compare_compilers: no build could be made" >&2
    exit 2
fi
first=${names[0]}
status=0
for v in "${names[@]}"; do
    [ "${hashes[$v]}" = "${hashes[$first]}" ] && continue
    status=1
    for key in cdt map render deform fast big; do
        a=$(echo "${hashes[$first]}" | grep -o "$key=[0-9a-f]*")
        b=$(echo "${hashes[$v]}" | grep -o "$key=[0-9a-f]*")
        [ "$a" = "$b" ] || echo "  $key: $first $a, $v $b" >&2
    done
done
if [ $status -eq 0 ]; then
    echo "compare_compilers: ${#names[@]} builds agree ($flags): ${names[*]}"
else
    echo "compare_compilers: builds DIFFER ($flags)" >&2
fi
exit $status
