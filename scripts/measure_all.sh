#!/usr/bin/env bash
# The README's accuracy and speed tables in one go: every data set with the default recogniser and with
# --recogniser heuristics, scored by motionscope eval, then the speed bench. Usage: scripts/measure_all.sh OUT
# (OUT gets runs/ and one eval-*.txt / eval-*.json per run; FRAMES720 may name a folder of 720p clip frames;
# CONDITIONS=1 also runs the sets re-encoded and mirrored, how much of the figures is the exact files).
set -u
S=${MOTIONSCOPE_DATA:-../shared/data}
F=${1:?usage: scripts/measure_all.sh OUT}
ms() { python -m motionscope.cli.main "$@"; }
mkdir -p "$F/runs"
for rec in learned heuristics; do
  for set in train more mcb; do
    case $set in
      train) gt=$S/davis2016-train; inputs=("$S"/davis2016-train/JPEGImages/480p/*) ;;
      more) gt=$S/davis2016-train-more; inputs=("$S"/davis2016-train-more/Videos/*.mp4) ;;
      mcb) gt=$S/moving-camera-boxes; inputs=("$S"/moving-camera-boxes/*/video.mp4) ;;
    esac
    ms batch "${inputs[@]}" --out "$F/runs/$set-$rec" --masks --workers 2 --quiet --recogniser $rec
    ms eval --gt "$gt" --pred "$F/runs/$set-$rec" > "$F/eval-$set-$rec.txt" 2>&1
    ms eval --gt "$gt" --pred "$F/runs/$set-$rec" --json > "$F/eval-$set-$rec.json" 2>/dev/null
  done
done
ms bench --data "$S/davis2016-train" > "$F/bench-davis.txt" 2>&1
if [ -n "${FRAMES720:-}" ]; then ms bench --data "$FRAMES720" > "$F/bench-720p.txt" 2>&1; fi
if [ -n "${CONDITIONS:-}" ]; then
  python scripts/conditions_check.py --data "$S/moving-camera-boxes" --conditions normal,flip --lossless > "$F/conditions-mcb.txt" 2>&1
  python scripts/conditions_check.py --data "$S/davis2016-train-more" --conditions normal,flip --lossless > "$F/conditions-more.txt" 2>&1
fi
