#!/bin/sh
# Hand-run real-data benchmark: fits one real EMA recording with `resynth` (EMA alone, coils
# attached from the data) and prints the plausibility figures: per-coil mean residual (with its
# RMS along the model's up and forward axes and its constant part), the
# fraction of frames at each hard limit, and the coil checks (jaw_open against the jaw coil's
# opening, tongue_tip_raise against the tip coil's height); then, for each tongue coil, the error
# of predicting it from the tongue fitted without it (`--hold-out`; HOLD_OUT=none skips).
#
# Usage: sh scripts/real-data-fit.sh [EMA LABELS [OUT]]
# Default: the MOCHA-TIMIT development utterance fsew0_001 in the folder $TALKINGHEAD_DEV_DATA
# (research-only licence: it is never copied into the project, and nothing computed from it is
# committed); the script skips with a message when that folder is absent. Any format
# `resynth --ema` reads works (see docs/recordings.md); extra resynth options go in $RESYNTH_ARGS.
set -e
DEV=${TALKINGHEAD_DEV_DATA:-dev-data-not-set}
EMA=${1:-$DEV/fsew0_001.ema}
LABELS=${2:-$DEV/fsew0_001.lab}
OUT=${3:-target/real-data-fit}
if [ ! -f "$EMA" ] || [ ! -f "$LABELS" ]; then
    echo "real-data-fit: skipped: $EMA or $LABELS is absent (the development data is not part of the project)"
    exit 0
fi
cargo build --release -p talkinghead-cli --bin talkinghead
TH=target/release/talkinghead
rm -rf "$OUT"
# shellcheck disable=SC2086
$TH resynth --ema "$EMA" --labels "$LABELS" --out "$OUT" $RESYNTH_ARGS 2>"$OUT.log" || {
    cat "$OUT.log"
    exit 1
}
python3 - "$OUT/report.json" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
s = r["session"]
print("reference: %s at %.3f s (%s)" % (r["reference"]["utterance"], r["reference"]["time_s"], r["reference"]["chosen_as"]))
if r.get("placement_search"):
    p = r["placement_search"]
    print("placement: rotated %+.1f deg, tongue scale %.2f, jaw pivot moved %s mm, lip gain %.1f, tongue gain %.1f"
          % (p["rotation_deg"], p["tongue_scale"], p["jaw_pivot_move_up_forward_mm"], p["lip_gain"], p["tongue_gain"]))
    for e in p.get("estimates", []):
        print("  %-18s %7.2f %-3s moved %+.1f prior sd%s" % (e["name"], e["value"], e["unit"], e["moved_sd"],
              "  <-- at its range's edge" if e["at_range_edge"] else ""))
print("frames fitted: %d" % s["frames"])
ok = True
print("per-coil mean residual (mm; target <= 2.0), its RMS along the model's up and forward axes and its constant part (model minus data):")
for q in s["points"]:
    flag = "" if q["mean_residual_mm"] is not None and q["mean_residual_mm"] <= 2.0 else "  <-- above 2 mm"
    ok &= flag == ""
    rms, mo = q.get("rms_up_forward_lateral_mm"), q.get("mean_offset_up_forward_lateral_mm")
    axes = "" if not rms or None in rms[:2] else "   RMS up %5.2f forward %5.2f, mean up %+5.2f forward %+5.2f" % (rms[0], rms[1], mo[0], mo[1])
    print("  %-16s %6.2f%s%s" % (q["name"], q["mean_residual_mm"], axes, flag))
print("frames at a hard limit (%; target <= 5 unless the limit is the neutral value):")
for a in s["at_hard_limit"]:
    for side in ("min", "max"):
        f = a["at_" + side]
        if f > 0:
            neutral = a[side + "_is_neutral"]
            flag = "" if neutral or f <= 0.05 else "  <-- above 5 %"
            ok &= flag == ""
            print("  %-20s %s %5.1f%s%s" % (a["name"], side, 100 * f, " (neutral)" if neutral else "", flag))
print("held at neutral: %s" % (", ".join("%s = %.3f" % (f["name"], f["value"]) for f in r["frozen"]) or "none"))
for c in r["coil_checks"]:
    want = 0.9 if c["check"].startswith("jaw_open") else 0.7
    flag = "" if c["r"] is not None and c["r"] >= want else "  <-- below %.1f" % want
    ok &= flag == ""
    print("check: %s: r = %.3f (target >= %.1f)%s" % (c["check"], c["r"], want, flag))
print("all targets met" if ok else "some targets NOT met")
PY
# Held-out tongue coils (no target: how well the fitted tongue moves like the speaker's): the
# recording fitted without each tongue coil in turn, that coil predicted from the fitted tongue
# (`resynth --hold-out`; its site along the tongue estimated from its data). HOLD_OUT=none skips.
[ "${HOLD_OUT:-all}" = none ] && exit 0
for COIL in tongue_tip tongue_body tongue_dorsum; do
    H="$OUT-hold-$COIL"
    rm -rf "$H"
    # shellcheck disable=SC2086
    if ! $TH resynth --ema "$EMA" --labels "$LABELS" --out "$H" --hold-out $COIL $RESYNTH_ARGS >"$H.log" 2>&1; then
        echo "held out $COIL: not fitted: $(tail -1 "$H.log")"
        continue
    fi
    python3 - "$H/report.json" <<'PY'
import json, sys
h = json.load(open(sys.argv[1]))["held_out"]
print("held out %-14s predicted with mean error %5.2f mm over %d frames (%.2f mm without its constant part %+.2f up, %+.2f forward; RMS up %.2f, forward %.2f)"
      % (h["coil"], h["mean_error_mm"], h["frames"], h["mean_error_without_offset_mm"],
         h["mean_offset_up_forward_mm"][0], h["mean_offset_up_forward_mm"][1],
         h["rms_up_forward_mm"][0], h["rms_up_forward_mm"][1]))
PY
done
