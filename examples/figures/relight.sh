#!/usr/bin/env bash
# Relighting pictures (thesis ch. 6; README "Relighting"):
#   bash examples/figures/relight.sh [OUT_DIR]   (default out/relight)
# The furry teapot with relightable fields (18 light directions) under a circling light
# (GIF) and under two coloured lights; a furry sphere lit from the side: baked, relit and
# the reference renderer. About 2 minutes on 2 cores (authoring ≈ 70 s, cached in OUT).
set -euo pipefail
OUT=${1:-out/relight}
L=${LUMITEX:-${CARGO_TARGET_DIR:-target}/release/lumitex}
[ -x "$L" ] || cargo build --release -q
mkdir -p "$OUT"
C="$OUT/cache"
"$L" render examples/scenes/relit_teapot_orbit.toml -o "$OUT/orbit" --cache "$C" >/dev/null
"$L" render examples/scenes/relit_two_lights.toml -o "$OUT/two" --cache "$C" >/dev/null
cp "$OUT/orbit/relit_teapot_orbit.gif" "$OUT/relit_orbit.gif"
cp "$OUT/two/frame_0000.png" "$OUT/relit_two_lights.png"
# The side-lit sphere: light from +x, the camera on +z (the terminator runs down the
# middle of the disc).
S="$OUT/sphere.toml"
sed -e 's#^folder = .*#folder = "sphere"#' -e 's#^frames = .*#frames = "0..1"#' \
    -e 's#^formats = .*#formats = ["png"]#' -e 's#^size = .*#size = [320, 320]#' \
    -e 's#^eye = .*#eye = [0, 0.3, 4.2]#' -e 's#^look_at = .*#look_at = [0, 0, 0]#' \
    -e 's#^orbit = .*##' -e 's#^direction = .*#direction = [1, 0.3, 0]#' \
    -e 's#surface = "teapot"#surface = "sphere"#' -e 's#tiles = \[8, 6\]#tiles = [8, 4]#' \
    examples/scenes/relit_teapot_orbit.toml > "$S"
sed -e 's#^lights = 18##' "$S" > "$OUT/sphere_baked.toml"
"$L" render "$S" -o "$OUT/sphere_relit" --cache "$C" >/dev/null
"$L" render "$OUT/sphere_baked.toml" -o "$OUT/sphere_baked" --cache "$C" >/dev/null
"$L" render "$S" --reference --spp 4 -o "$OUT/sphere_ref" >/dev/null
for k in relit baked; do
  "$L" compare "$OUT/sphere_$k/frame_0000.png" "$OUT/sphere_ref/frame_0000.png" \
      --mask "$OUT/sphere_ref/frame_0000.mask.png" --json > "$OUT/sphere_$k.json"
done
echo "wrote $OUT/relit_orbit.gif, $OUT/relit_two_lights.png, $OUT/sphere_{baked,relit,ref}/frame_0000.png, $OUT/sphere_{baked,relit}.json"
