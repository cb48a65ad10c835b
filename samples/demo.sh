#!/bin/sh
# The sample cases of samples/data, rendered with build/morph into out/ (or $OUT).
# `make demo` builds everything and runs this from the repository root.
set -e
cd "$(dirname "$0")/.."

# BUILD is the build folder `make BUILD=...` used; MORPH names the tool directly.
MORPH=${MORPH:-${BUILD:-build}/morph}
OUT=${OUT:-out}
D=samples/data
THREADS=${THREADS:-2}

if [ ! -x "$MORPH" ]; then
    echo "demo: $MORPH not found; run make first" >&2
    exit 1
fi
mkdir -p "$OUT"
start=$(date +%s)

run() {
    echo "+ $*"
    "$@"
}

# 1. An object morph: a round cartoon face into a cat's head (outline, eyes as circles, nose
#    point, mouth and brow strokes) on one shared background colour.
run "$MORPH" frames "$D/sun.png" "$D/cat.png" "$D/heads.morph" -o "$OUT/heads/" -n 24 \
    --gif "$OUT/heads.gif" --strip "$OUT/heads_strip.png" --ease linear --background 244,238,228 \
    --quality high --threads "$THREADS" --quiet

# 2. A whole-picture morph: the cat's face into the astronaut's (eyes, pupils, brows, nose,
#    mouth, cheeks, jaw and head outline).
run "$MORPH" frames "$D/chelsea.png" "$D/astronaut_face.png" "$D/faces.morph" -o "$OUT/faces/" -n 30 \
    --gif "$OUT/faces.gif" --strip "$OUT/faces_strip.png" --ease linear --dissolve 0.1,0.9 \
    --quality high --threads "$THREADS" --quiet

# 3. An edit: the horse lowers its head and steps forward with a hind leg; the areas they leave are inpainted.
run "$MORPH" deform "$D/horse.png" "$D/horse_edit.morph" -o "$OUT/horse_edit.png" \
    --gif "$OUT/horse_edit.gif" --quiet

# 4. Smoothing: a grid under a strong edit (two strokes bent), deformed by the unsmoothed map (the
#    paper's, creased along its coarse triangles' edges) and by the smoothed one (--smooth), and
#    the two side by side (left unsmoothed) when python3 is there.
run "$MORPH" deform "$D/grid.png" "$D/grid_warp.morph" -o "$OUT/grid_unsmoothed.png" --quiet
run "$MORPH" deform "$D/grid.png" "$D/grid_warp.morph" -o "$OUT/grid_smoothed.png" --smooth --quiet
if command -v python3 >/dev/null 2>&1; then
    run python3 "$D/make_grid.py" --side "$OUT/grid_unsmoothed.png" "$OUT/grid_smoothed.png" "$OUT/grid_smooth.png"
fi

# 5. The in-between path: a figure raises its arm by 130 degrees. Each frame shows the rigid path
#    (the arm swings round at its full length) beside the linear one (the arm shrinks as it turns);
#    the strip has the rigid frames above the linear ones.
run "$MORPH" frames "$D/arm_down.png" "$D/arm_up.png" "$D/arm.morph" --path both -n 24 \
    --gif "$OUT/arm_paths.gif" --strip "$OUT/arm_paths_strip.png" --ease linear --background 244,238,228 \
    --quality high --threads "$THREADS" --quiet

# 6. A zero-input morph: a fish sprite into a bird sprite, both with a see-through eye. --auto
#    traces their outlines from the alpha channels, pairs them (outline with outline, eye with
#    eye) and aligns them; no constraint file.
run "$MORPH" frames "$D/fish.png" "$D/bird.png" --auto -o "$OUT/sprites/" -n 24 \
    --gif "$OUT/sprites.gif" --strip "$OUT/sprites_strip.png" --ease linear --background 244,238,228 \
    --quality high --threads "$THREADS" --quiet

echo
echo "demo: wrote, in $(( $(date +%s) - start )) s:"
for f in "$OUT/heads.gif" "$OUT/heads_strip.png" "$OUT/heads/" \
         "$OUT/faces.gif" "$OUT/faces_strip.png" "$OUT/faces/" \
         "$OUT/horse_edit.png" "$OUT/horse_edit.gif" "$OUT/grid_unsmoothed.png" "$OUT/grid_smoothed.png" \
         "$OUT/arm_paths.gif" "$OUT/arm_paths_strip.png" "$OUT/sprites.gif" "$OUT/sprites_strip.png" "$OUT/sprites/"; do
    if [ -e "$f" ]; then
        echo "  $f"
    else
        echo "demo: expected $f, not written" >&2
        exit 1
    fi
done
