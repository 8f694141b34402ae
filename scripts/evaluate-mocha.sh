#!/usr/bin/env bash
# Hand-run check of the default mapping against one MOCHA-TIMIT utterance (docs/evaluate.md).
# The utterance is research-only: it is read where it lies and nothing is written into the
# project. Skips with a message when the data folder is absent.
#   scripts/evaluate-mocha.sh [DATA_DIR] [extra evaluate options…]
# DATA_DIR defaults to $TALKINGHEAD_DEV_DATA: a folder holding fsew0_001.ema and fsew0_001.lab.
set -euo pipefail
data="${1:-${TALKINGHEAD_DEV_DATA:-dev-data-not-set}}"
shift || true
if [ ! -f "$data/fsew0_001.ema" ]; then
  echo "skipped: $data/fsew0_001.ema not found (the MOCHA-TIMIT development utterance)"
  exit 0
fi
# The MOCHA ASCII .ema is read directly (docs/recordings.md: MOCHA ASCII); nothing is written
# into the project.
exe="${TALKINGHEAD:-target/release/talkinghead}"
[ -x "$exe" ] || cargo build --release --bin talkinghead
"$exe" evaluate --ema "$data/fsew0_001.ema" --labels "$data/fsew0_001.lab" --symbols mocha "$@"
echo
echo "look-ahead cost (r at lag 0 per channel):"
for ms in 50 80 100 150 200 300 2000; do
  printf '%5s ms ' "$ms"
  "$exe" evaluate --ema "$data/fsew0_001.ema" --labels "$data/fsew0_001.lab" --symbols mocha \
    --lookahead-ms "$ms" | awk '/_mm / { printf "%s %s  ", $1, $2 } END { print "" }'
done
