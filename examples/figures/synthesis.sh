#!/usr/bin/env bash
# Thesis 4.3 / Figs 4.5–4.7 in spirit: De Bonet's multi-resolution synthesis of three
# 128×128 inputs — wicker from above and fur from above (rendered by lumitex) and
# turbulence noise — at thresholds 0, 1, 2, 3 and 4 (256×256 each), and the rows
# assembled into one picture (Python 3 with Pillow):
#   bash examples/figures/synthesis.sh [OUT_DIR]   (default out/synthesis)
set -euo pipefail
OUT=${1:-out/synthesis}
L=${LUMITEX:-${CARGO_TARGET_DIR:-target}/release/lumitex}
[ -x "$L" ] || cargo build --release -q
mkdir -p "$OUT"
F="$OUT/fields"
mkdir -p "$F"
[ -f "$F/fur.lfz" ] || "$L" author fur --res 128x128x16x16 --spp 1 -o "$F/fur.lfz" >/dev/null
[ -f "$F/wicker.lfz" ] || "$L" author wicker --res 128x128x16x16 --spp 1 -o "$F/wicker.lfz" >/dev/null
TOP="--surface plane --tiles 2,2 --eye 0,20,0.0001 --look-at 0,0,0 --up 0,0,-1 --fov 2.9 --size 128x128 --background 0,0,0"
"$L" texture "$F/wicker.lfz" $TOP --base 0.35,0.25,0.12 -o "$OUT/wicker_in.png" >/dev/null
"$L" texture "$F/fur.lfz" $TOP --base 0.53,0.41,0.29 -o "$OUT/fur_in.png" >/dev/null
"$L" noise --kind turbulence --size 128x128 --scale 4 -o "$OUT/turbulence_in.png" >/dev/null
for n in wicker fur turbulence; do
  for t in 0 1 2 3 4; do
    "$L" synthesize "$OUT/${n}_in.png" --size 256x256 --threshold $t --seed 1 -o "$OUT/${n}_t$t.png"
  done
done
python3 - "$OUT" <<'PY'
import sys
from PIL import Image
out = sys.argv[1]
ts = ["0", "1", "2", "3", "4"]
sheet = Image.new("RGB", (138 + 5 * 260, 3 * 262), (255, 255, 255))
for r, n in enumerate(["wicker", "fur", "turbulence"]):
    sheet.paste(Image.open(f"{out}/{n}_in.png").convert("RGB"), (0, r * 262 + 64))
    for k, t in enumerate(ts):
        sheet.paste(Image.open(f"{out}/{n}_t{t}.png").convert("RGB"), (138 + k * 260, r * 262))
sheet.resize((sheet.width * 2 // 3, sheet.height * 2 // 3), Image.LANCZOS).save(f"{out}/synthesis.png")
print(f"wrote {out}/synthesis.png")

# The repeat at the input's period: the normalised autocorrelation of luminance at a
# toroidal lag of 128 px (the larger of x and y), as lumitex::synth::autocorrelation.
def repeat(path):
    img = Image.open(path).convert("RGB")
    w, h = img.size
    px = img.load()
    lum = [[0.2126 * px[x, y][0] + 0.7152 * px[x, y][1] + 0.0722 * px[x, y][2] for x in range(w)] for y in range(h)]
    mean = sum(map(sum, lum)) / (w * h)
    den = sum((v - mean) ** 2 for row in lum for v in row)
    def r(dx, dy):
        return sum((lum[y][x] - mean) * (lum[(y + dy) % h][(x + dx) % w] - mean) for y in range(h) for x in range(w)) / den
    return max(r(128, 0), r(0, 128))
for n in ["wicker", "fur", "turbulence"]:
    print(n, " ".join(f"t{t} {repeat(f'{out}/{n}_t{t}.png'):.3f}" for t in ts))
PY
