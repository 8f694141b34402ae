#!/usr/bin/env bash
# Hand-run loop fit → train → evaluate on the MOCHA-TIMIT development utterance
# (docs/evaluate.md, "The loop"). One utterance: the trained mapping is scored in-sample.
# The utterance is research-only: it is read where it lies and everything computed from it goes
# under OUT (default: a fresh folder under /tmp), never into the project. Skips with a message
# when the data folder is absent.
#   scripts/train-mocha.sh [DATA_DIR] [OUT]
# DATA_DIR defaults to $TALKINGHEAD_DEV_DATA: a folder holding fsew0_001.ema and fsew0_001.lab.
set -euo pipefail
data="${1:-${TALKINGHEAD_DEV_DATA:-dev-data-not-set}}"
if [ ! -f "$data/fsew0_001.ema" ] || [ ! -f "$data/fsew0_001.lab" ]; then
  echo "skipped: $data/fsew0_001.ema or .lab not found (the MOCHA-TIMIT development utterance)"
  exit 0
fi
out="${2:-$(mktemp -d /tmp/th-train-mocha.XXXXXX)}"
exe="${TALKINGHEAD:-target/release/talkinghead}"
[ -x "$exe" ] || cargo build --release --bin talkinghead
"$exe" resynth --ema "$data/fsew0_001.ema" --labels "$data/fsew0_001.lab" --out "$out/fit"
"$exe" train --tracks "$out/fit" --labels "$data" --symbols mocha --holdout-every 0 \
  --out "$out/m.json"
echo
echo "default mapping:"
"$exe" evaluate --ema "$data/fsew0_001.ema" --labels "$data/fsew0_001.lab" --symbols mocha
echo
echo "trained mapping (in-sample: trained on this utterance):"
"$exe" evaluate --ema "$data/fsew0_001.ema" --labels "$data/fsew0_001.lab" --symbols mocha \
  --mapping "$out/m.json"
echo "outputs in $out"
