#!/usr/bin/env bash
# Set up (scripts/setup.sh) and run a first experiment; outputs go to rig-output/.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
export MUJOCO_GL="${MUJOCO_GL:-osmesa}"
RIG=.venv/bin/rig
OUT=${1:-rig-output}
mkdir -p "$OUT"
echo "== rig verify: the engine against the closed form"
$RIG verify --out "$OUT/verify"
echo "== rig twitch: plantaris against 300 g on a 66 g/mm spring (Figs. 4-5)"
$RIG twitch --ke 66 --M 300 --out "$OUT/twitch"
echo "== rig response: Poisson train, elastic load 66 g/mm"
$RIG response --ke 66 --out "$OUT/response"
echo "== rig regress --quick: the engine against the exact discrete map, to round-off"
$RIG regress --quick --out "$OUT/regress"
echo "== rig reproduce: the paper's experiments, figure by figure"
$RIG reproduce --out "$OUT/reproduce"
echo "== rig identify: two noisy recordings (20 g/mm and isometric) back to ki, kp, B, C, beta"
$RIG response --ke 20 --noise 5% --seed 1 --out "$OUT/noisy-ke20"
$RIG response --ke inf --noise 5% --seed 2 --out "$OUT/noisy-iso"
$RIG identify "$OUT/noisy-ke20/response.npz" "$OUT/noisy-iso/response.npz" --out "$OUT/identify"
echo "== rig render: a twitch video"
$RIG render --ke 66 --M 300 --out "$OUT/twitch.mp4"
echo "outputs are in $OUT/"
