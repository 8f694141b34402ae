#!/bin/sh
# The paper's pipeline end to end on a simulated session: simulate all corpora (eSpeak NG speaks
# them), fit them (sections 4.1-4.3, with the accuracy against the truth), render two fitted
# utterances side by side with their audio, and print Table 1 (section 5).
# Usage: sh scripts/paper-pipeline.sh [OUT] [SEED]   (run scripts/install-deps.sh first)
set -e
OUT=${1:-target/paper-pipeline}
SEED=${2:-1}
cargo build --release -p talkinghead-cli
TH=target/release/talkinghead
$TH simulate --corpus all --out "$OUT/session" --seed "$SEED"
# --refine-markers 4: beyond the paper's eq. 7 (see docs/recordings.md); 0 fits exactly as the paper.
$TH resynth --dir "$OUT/session" --out "$OUT/fitted" --refine-markers 4 --attach landmarks \
    --render-only vcv_apa --render-only sent_00
$TH correlate --dir "$OUT/session"
echo "fitted tracks, residuals and the videos vcv_apa.mp4, sent_00.mp4 are in $OUT/fitted"
