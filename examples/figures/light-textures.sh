#!/usr/bin/env bash
# Reproduces the light texture figures of thesis chapters 4 and 5 with the lumitex CLI:
#   bash examples/figures/light-textures.sh [OUT_DIR]   (default out/figures)
# Authors the fields once (about 40 s on 2 cores), then renders each figure (< 1 s each).
set -euo pipefail
OUT=${1:-out/figures}
L=${LUMITEX:-${CARGO_TARGET_DIR:-target}/release/lumitex}
[ -x "$L" ] || cargo build --release -q
mkdir -p "$OUT"
F="$OUT/fields"
mkdir -p "$F"
author() { [ -f "$F/$1.lfz" ] || "$L" author "${@:2}" -o "$F/$1.lfz" >/dev/null; }
author fur fur --res 128x128x16x16 --spp 1
author wicker wicker --res 128x128x16x16 --spp 1
author edge fur-edge --res 128x64x16x16 --spp 1
author edge_back fur-edge --res 128x64x16x16 --spp 1 --set lit=back
BG=0.05,0.05,0.07
POT="--eye 5,4.5,8.5 --look-at 0.2,1.3,0 --fov 36"
SIL="--shell 0.18 --edge $F/edge.lfz --edge-back $F/edge_back.lfz"
tex() { "$L" texture "$@" --background $BG >/dev/null; }

# Fig 4.2: a 3×3 fur light texture on a curved sheet.
tex "$F/fur.lfz" --surface sheet --tiles 3,3 --eye 0,2.3,2.4 --look-at 0,0.15,0 --fov 42 --size 360x300 -o "$OUT/fig4_2_sheet.png"
# Fig 4.9: the teapot untextured, and its inner/outer surfaces' classes (Table 3).
tex "$F/fur.lfz" --surface teapot --tiles 8,6 $POT --size 360x300 --untextured -o "$OUT/fig4_9_teapot.png"
tex "$F/fur.lfz" --surface teapot --tiles 8,6 $POT --size 360x300 $SIL --classes -o "$OUT/fig4_9_classes.png"
# Fig 4.11: grafted silhouettes (close-up of the lid and handle), and the same without.
CLOSE="--eye -3.2,3.6,4.6 --look-at -1.6,2.2,0 --fov 30 --size 360x300"
tex "$F/fur.lfz" --surface teapot --tiles 8,6 $CLOSE -o "$OUT/fig4_11_without.png"
tex "$F/fur.lfz" --surface teapot --tiles 8,6 $CLOSE $SIL -o "$OUT/fig4_11_grafted.png"
# Fig 4.12: varying silhouette size from a smooth height texture, and its scale factors.
VAR="--scale noise:1.4,0.9,3"
tex "$F/fur.lfz" --surface teapot --tiles 8,6 $POT --size 360x300 $SIL $VAR -o "$OUT/fig4_12_varying.png"
tex "$F/fur.lfz" --surface teapot --tiles 8,6 $POT --size 360x300 $SIL $VAR --classes -o "$OUT/fig4_12_scale.png"
# Fig 5.1 wicker teapot, Fig 5.2 furry teapot, Fig 5.3 fur hat.
tex "$F/wicker.lfz" --surface teapot --tiles 12,8 $POT --size 360x300 --base 0.35,0.25,0.12 -o "$OUT/fig5_1_wicker_teapot.png"
tex "$F/fur.lfz" --surface teapot --tiles 8,6 $POT --size 360x300 $SIL -o "$OUT/fig5_2_furry_teapot.png"
tex "$F/fur.lfz" --surface hat --tiles 14,6 --eye 0,1.9,2.6 --look-at 0,0.28,0 --fov 40 --size 360x300 --shell 0.12 --edge "$F/edge.lfz" --edge-back "$F/edge_back.lfz" --base 0.2,0.12,0.06 -o "$OUT/fig5_3_fur_hat.png"
# Fig 5.5: the teapot in procedural wind, a sequence and a GIF (the built-in demo).
"$L" demo -o "$OUT/fig5_5" >/dev/null
# Its strip, frames 0, 12, 24 and 36 side by side (README), where Python has Pillow.
python3 - "$OUT/fig5_5" "$OUT/fig5_5_wind_strip.png" <<'PY' 2>/dev/null || echo "fig5_5_wind_strip.png skipped (needs python3 with Pillow)"
import sys
from PIL import Image
frames = [Image.open(f"{sys.argv[1]}/frame_{k:04}.png") for k in (0, 12, 24, 36)]
w, h = frames[0].size
strip = Image.new("RGBA", (w * len(frames), h))
for k, f in enumerate(frames):
    strip.paste(f, (k * w, 0))
strip.save(sys.argv[2])
PY
echo "wrote $OUT"
