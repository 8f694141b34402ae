#!/usr/bin/env bash
# Hand-run check of the default mapping against one MOCHA-TIMIT utterance (docs/evaluate.md).
# The utterance is research-only: it is converted under /tmp and nothing is written into the
# project. Skips with a message when the data folder is absent.
#   scripts/evaluate-mocha.sh [DATA_DIR] [extra evaluate options…]
set -euo pipefail
data="${1:-../shared/data/mocha_timit_fsew0_001}"
shift || true
if [ ! -f "$data/fsew0_001.ema" ]; then
  echo "skipped: $data/fsew0_001.ema not found (the MOCHA-TIMIT development utterance)"
  exit 0
fi
tmp="$(mktemp -d /tmp/th-mocha.XXXXXX)"
# MOCHA (Qin & Carreira-Perpinan's ASCII): time, flag, 20 values /100 = mm, x grows posteriorly.
awk 'BEGIN { OFS = "\t"; print "time","upper_incisor_x","upper_incisor_y","lower_incisor_x","lower_incisor_y","upper_lip_x","upper_lip_y","lower_lip_x","lower_lip_y","tongue_tip_x","tongue_tip_y","tongue_body_x","tongue_body_y","tongue_dorsum_x","tongue_dorsum_y" }
     NF >= 22 { print $1, -$3/100, $8/100, -$4/100, $9/100, -$5/100, $10/100, -$6/100, $11/100, -$7/100, $12/100, -$13/100, $18/100, -$14/100, $19/100 }' \
  "$data/fsew0_001.ema" > "$tmp/fsew0_001.ema.tsv"
exe="${TALKINGHEAD:-target/release/talkinghead}"
[ -x "$exe" ] || cargo build --release --bin talkinghead
"$exe" evaluate --ema "$tmp/fsew0_001.ema.tsv" --labels "$data/fsew0_001.lab" --symbols mocha "$@"
echo
echo "look-ahead cost (r at lag 0 per channel):"
for ms in 50 80 100 150 200 300 2000; do
  printf '%5s ms ' "$ms"
  "$exe" evaluate --ema "$tmp/fsew0_001.ema.tsv" --labels "$data/fsew0_001.lab" --symbols mocha \
    --lookahead-ms "$ms" | awk '/_mm / { printf "%s %s  ", $1, $2 } END { print "" }'
done
rm -rf "$tmp"
