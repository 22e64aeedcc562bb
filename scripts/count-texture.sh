#!/usr/bin/env bash
# Instructions per frame of one `bench --texture` row, counted by callgrind: the same figure
# run after run, whatever else the machine is doing, where frame times on these shared
# machines drift by 10-20 % (scripts/ab-texture.sh). A frame's instructions are not its
# time (cache misses and the second core are not in them), so this is the companion of a
# timing, not its replacement: it shows a change of a few per cent that timings cannot,
# and where in the frame it fell.
#
#   scripts/count-texture.sh VARIANT BIN [BIN2] [bench args...]
#
# VARIANT: a row of `bench --texture --variant`: wind, silhouettes, texture, wind-only, still,
# fast-wind, fast-still, fast-wind-only, fast-texture, fast-untextured or untextured.
# Each binary runs the row under callgrind twice, for FEW and MANY frames (default 2 and
# 6; set COUNT_FRAMES="A B"), on one thread (rayon's idle threads spin, which would add
# instructions that depend on the schedule); the difference over MANY - FEW frames is a
# frame's count without the set-up. With two binaries it prints both and their ratio,
# then the functions whose counts moved most. Needs valgrind (Debian's valgrind) and
# python3. Fields are authored once into a shared cache, outside the counts.
set -euo pipefail
variant=${1:?usage: count-texture.sh VARIANT BIN [BIN2] [bench args...]}
a=${2:?usage: count-texture.sh VARIANT BIN [BIN2] [bench args...]}
b=
if [[ $# -ge 3 && $3 != -* ]]; then
  b=$3
  shift 3
else
  shift 2
fi
read -r few many <<<"${COUNT_FRAMES:-2 6}"
(( many > few )) || { echo "COUNT_FRAMES: the second count must exceed the first" >&2; exit 2; }
command -v valgrind >/dev/null || { echo "count-texture.sh: valgrind not found (apt-get install valgrind)" >&2; exit 2; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
args=(bench --texture --variant "$variant" --cache "$work/cache" "$@")
"$a" "${args[@]}" --frames 1 >/dev/null
count() { # BIN FRAMES OUT
  RAYON_NUM_THREADS=1 valgrind --tool=callgrind --callgrind-out-file="$3" \
    "$1" "${args[@]}" --frames "$2" >/dev/null 2>"$3.log"
  callgrind_annotate --threshold=100 --auto=no --tree=none --inclusive=no "$3" >"$3.txt"
}
for bin in "$a" ${b:+"$b"}; do
  k=$([[ $bin == "$a" ]] && echo a || echo b)
  count "$bin" "$few" "$work/$k.few"
  count "$bin" "$many" "$work/$k.many"
done
python3 - "$work" "$few" "$many" "$a" "$b" <<'EOF'
import re, sys
work, few, many, a, b = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4], sys.argv[5]
def load(path):
    by = {}
    for line in open(path):
        m = re.match(r'\s*([\d,]+) \([ \d.]+%\)\s+(.*)$', line)
        if m and 'PROGRAM TOTALS' not in line:
            # file:function [object] -> function (a function's lines in several files summed)
            name = re.sub(r' \[/.*\]$', '', m.group(2)).partition(':')[2]
            by[name] = by.get(name, 0) + int(m.group(1).replace(',', ''))
    return by
def per_frame(k):
    f, m = load(f'{work}/{k}.few.txt'), load(f'{work}/{k}.many.txt')
    return {n: (m.get(n, 0) - f.get(n, 0)) / (many - few) for n in set(f) | set(m)}
pa = per_frame('a')
ta = sum(pa.values())
print(f'instructions per frame (callgrind, one thread, {many} - {few} frames):')
print(f'  {a}: {ta / 1e6:.2f} M')
if not b:
    for n, v in sorted(pa.items(), key=lambda x: -x[1])[:20]:
        print(f'  {v / 1e6:9.2f} M {100 * v / ta:5.1f} %  {n[:110]}')
    sys.exit(0)
pb = per_frame('b')
tb = sum(pb.values())
print(f'  {b}: {tb / 1e6:.2f} M ({tb / ta:.4f}x)')
print('functions that moved most (M per frame, first -> second):')
moved = sorted(set(pa) | set(pb), key=lambda n: -abs(pb.get(n, 0) - pa.get(n, 0)))
for n in moved[:15]:
    x, y = pa.get(n, 0), pb.get(n, 0)
    print(f'  {x / 1e6:8.2f} -> {y / 1e6:8.2f}  {n[:110]}')
EOF
