#!/bin/sh
# The paper's pipeline end to end on a simulated session: simulate all corpora, fit them
# (sections 4.1-4.3, with the accuracy against the truth), and print Table 1 (section 5).
set -e
OUT=${1:-target/paper-pipeline}
cargo build --release -p talkinghead
TH=target/release/talkinghead
$TH simulate --corpus all --out "$OUT/session" --seed 1
$TH resynth --dir "$OUT/session" --out "$OUT/fitted"
$TH correlate --dir "$OUT/session"
