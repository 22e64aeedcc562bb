#!/usr/bin/env bash
# Thesis 4.3 in 4D (issue 15): light textures synthesised from the fur patch.
#  1. `lumitex bench --repetition`: a 12×12-tile plane of fur from 45° with the patch
#     tiled, with 4×4 De Bonet syntheses at thresholds 1, 2, 3 and with a 4×4 quilt; the
#     correlation at one tile and at four (its table on standard output);
#  2. the furry teapot of Fig 5.2 with the patch and with its 4×4 quilt;
# and the pictures for the README (Python 3 with Pillow):
#   bash examples/figures/synthesis-4d.sh [OUT_DIR]   (default out/synthesis-4d)
set -euo pipefail
OUT=${1:-out/synthesis-4d}
L=${LUMITEX:-${CARGO_TARGET_DIR:-target}/release/lumitex}
[ -x "$L" ] || cargo build --release -q
mkdir -p "$OUT"
"$L" bench --repetition -o "$OUT/repetition"
"$L" render examples/scenes/fig5_2_furry_teapot.toml -o "$OUT/teapot_patch" >/dev/null
"$L" render examples/scenes/furry_teapot_synthesized.toml -o "$OUT/teapot_quilt" >/dev/null
python3 - "$OUT" <<'PY'
import sys
from PIL import Image
out = sys.argv[1]
rep = Image.open(f"{out}/repetition/repetition.png").convert("RGB")
n = rep.width // 500
# The patch, De Bonet at threshold 2 and the quilt: the middle of each frame at 2×.
pick = [0, 2, n - 1]
strip = Image.new("RGB", (3 * 400 + 20, 400), (255, 255, 255))
for k, i in enumerate(pick):
    crop = rep.crop((i * 500 + 150, 150, i * 500 + 350, 350)).resize((400, 400), Image.NEAREST)
    strip.paste(crop, (k * 410, 0))
strip.save(f"{out}/repetition_strip.png")
a = Image.open(f"{out}/teapot_patch/frame_0000.png").convert("RGB")
b = Image.open(f"{out}/teapot_quilt/frame_0000.png").convert("RGB")
pair = Image.new("RGB", (a.width * 2 + 10, a.height), (255, 255, 255))
pair.paste(a, (0, 0))
pair.paste(b, (a.width + 10, 0))
pair.save(f"{out}/teapot_synthesized.png")
print(f"wrote {out}/repetition_strip.png and {out}/teapot_synthesized.png")
PY
