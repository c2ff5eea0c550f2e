#!/bin/sh
# Runs the section 4 studies at the scale of docs/paper-reproduction.md and draws its pictures.
# Every study writes docs/figures/NAME.csv and keeps its finished simulations in NAME.csv.checkpoint
# while it runs, so the script can be stopped (Ctrl-C) and started again without recomputing them. Usage, from the repository root:
#   studies/run-paper.sh [PDAMP] [FIGURE...]      e.g. studies/run-paper.sh build/pdamp fig17 fig20
set -e
PDAMP=${1:-build/pdamp}
[ $# -gt 0 ] && shift
FIGS=${*:-"fig17 fig20 fig18 fig16 fig12 fig15 fig19 fig11 fig14 fig13"}
OUT=docs/figures
mkdir -p "$OUT"
run() {  # NAME, then extra options
  name=$1; shift
  file=$(ls studies/"$name"-*.json)
  stem=$OUT/$(basename "$file" .json)
  echo "== $file" >&2
  "$PDAMP" study "$file" --csv "$stem.csv" --resume --plot "$stem.svg" "$@" > "$stem.txt"
  cat "$stem.txt"
}
for f in $FIGS; do
  case $f in
    fig11) run fig11 --plot-eme "$OUT/fig11-number-size-eme.svg" ;;
    fig12) run fig12 ;;
    fig13) run fig13 --plot-filling "$OUT/fig13-material-number-filling.svg" ;;
    fig14) run fig14 --plot-eme "$OUT/fig14-container-eme.svg" --plot-impacts "$OUT/fig14-container-impacts.svg" ;;
    fig15) run fig15 --plot-eme "$OUT/fig15-mass-ratio-eme.svg" ;;
    fig16) run fig16 ;;
    fig17) run fig17 --plot-eme "$OUT/fig17-restitution-eme.svg" ;;
    fig18) run fig18 --plot-eme "$OUT/fig18-damping-eme.svg" --plot-min "$OUT/fig18-damping-min.svg" ;;
    fig19) run fig19 ;;
    fig20) run fig20 --plot-filling "$OUT/fig20-friction-filling.svg" ;;
    *) echo "unknown figure $f" >&2; exit 2 ;;
  esac
done
