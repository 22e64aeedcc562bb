#!/usr/bin/env bash
# A/B timing of two lumitex builds on the furry-teapot frame bench (`bench --texture`).
#
#   scripts/ab-texture.sh BASE_BIN NEW_BIN [ROUNDS] [bench args...]
#
# Shared machines drift by tens of percent within minutes, so a figure from one run says
# little and two runs minutes apart say less. This alternates the two binaries ROUNDS
# times (default 8), short runs each, with the fields authored once into a shared cache,
# and prints each variant's best (minimum) frame and pass times per binary and their
# ratio NEW / BASE, then the noise floor this run saw (each binary's odd rounds against
# its even ones: a ratio inside that spread is not a measurement). Both binaries must
# know `bench --cache`. One binary given as both BASE and NEW has read 0.88-1.14x in a
# 6-round run here, so a change worth a few percent needs 16 rounds or more, both
# orders, and is best measured in one binary with both paths behind an environment
# variable (two wrapper scripts, one setting it), which also rules out code layout.
set -euo pipefail
base=${1:?usage: ab-texture.sh BASE_BIN NEW_BIN [ROUNDS] [bench args...]}
new=${2:?usage: ab-texture.sh BASE_BIN NEW_BIN [ROUNDS] [bench args...]}
rounds=${3:-8}
shift $(( $# < 3 ? $# : 3 ))
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
args=(bench --texture --frames 8 --cache "$work/cache" "$@")
# Author the shared fields (and warm both binaries) outside the timed rounds.
"$base" "${args[@]}" >/dev/null
"$new" "${args[@]}" >/dev/null
# The order alternates (base first, then new first): on a busy machine the second of two
# back-to-back runs can read 10-15 % slower, identical binaries included.
for r in $(seq "$rounds"); do
  if (( r % 2 )); then
    "$base" "${args[@]}" >"$work/base.$r"
    "$new" "${args[@]}" >"$work/new.$r"
  else
    "$new" "${args[@]}" >"$work/new.$r"
    "$base" "${args[@]}" >"$work/base.$r"
  fi
done
python3 - "$work" "$rounds" <<'PY'
import sys, collections
work, rounds = sys.argv[1], int(sys.argv[2])
def best(tag, which=range(1, rounds + 1)):
    runs = collections.defaultdict(list)
    for r in which:
        for line in open(f"{work}/{tag}.{r}"):
            words = line.split()
            nums = [i for i, w in enumerate(words) if w.replace(".", "", 1).isdigit()]
            if not nums or not line[0].isalpha() or line.startswith(("furry", "variant")):
                continue
            name = " ".join(words[: nums[0]])
            v = [float(w) for w in words[nums[0]:]]
            # frame ms, trace, transform, look-up
            runs[name].append((v[0], v[3], v[4], v[5]))
    return {k: [min(x[i] for x in v) for i in range(4)] for k, v in runs.items()}
b, n = best("base"), best("new")
print(f"best of {rounds} alternating runs (ms): base -> new (ratio)")
print(f"{'variant':44} {'frame':>24} {'trace':>22} {'transform':>22} {'look-up':>22}")
for k in b:
    # (A pass a row does not have reads 0: no ratio.)
    cells = [
        f"{x:7.2f} -> {y:7.2f} ({y / x:4.2f})" if x > 0 else f"{x:7.2f} -> {y:7.2f}   (-) "
        for x, y in zip(b[k], n.get(k, [0.0] * 4))
    ]
    print(f"{k:44} " + " ".join(f"{c:>22}" for c in cells))
# The noise floor, from each binary against itself: the best of its odd rounds over the
# best of its even rounds, per variant and column (BASE runs first in odd rounds and
# second in even ones, NEW the reverse, so the spread includes any bias of running
# second). A ratio above that lies inside this spread says nothing.
if rounds >= 4:
    spread = []
    for tag in ("base", "new"):
        odd = best(tag, range(1, rounds + 1, 2))
        even = best(tag, range(2, rounds + 1, 2))
        spread += [y / x for k in odd for x, y in zip(odd[k], even[k]) if x > 0.5]
    lo, hi = min(spread), max(spread)
    print(f"A/A (each binary's odd rounds against its even ones): {lo:4.2f}-{hi:4.2f}")
PY
