#!/usr/bin/env bash
# Regenerates docs/gallery/ (the paper's figures, drawn by fgdyn from the real factor graphs
# and plans) with the release CLI:   bash tools/gallery.sh
# docs/gallery/hybrid_custom.txt (the CUSTOM ordering) is hand-written and kept; everything
# else in docs/gallery/ except README.md is rewritten. PNG previews: set GALLERY_PNG=1
# (needs rsvg-convert; written to target/gallery-png/, not committed).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p fgdyn-cli
F="$PWD/target/release/fgdyn"
G=docs/gallery
RRR=models/rrr.urdf
PUMA=models/puma560.urdf
INV=(--problem inverse)
FWD=(--problem forward)
HYB=(--problem hybrid) # q̈ known at joint 1, τ at joints 2 and 3 (paper Fig. 8)
mkdir -p "$G"
rm -rf "$G"/fig*.svg "$G"/fig05_steps "$G"/*.html "$G"/hybrid_md.txt "$G"/table3.txt "$G"/algorithm1_rrr_rnea.txt

# Fig. 1: the PUMA 560 factor graph with all variables and the known quantities.
"$F" graph "$PUMA" "${INV[@]}" --known -o "$G/fig01_puma560_factor_graph.svg"
# Fig. 3: the 3R arm's inverse-dynamics factor graph with the known variables.
"$F" graph "$RRR" "${INV[@]}" --known -o "$G/fig03_rrr_inverse_known.svg"
# Fig. 4: the simplified graph (unknowns only) and its block matrix A (RNEA column order).
"$F" graph "$RRR" "${INV[@]}" -o "$G/fig04a_rrr_graph.svg"
"$F" matrix "$RRR" "${INV[@]}" --ordering rnea -o "$G/fig04b_rrr_matrix_rnea.svg"
# Fig. 5: the RNEA elimination step by step (a–c) and its Bayes net (d).
"$F" dag "$RRR" "${INV[@]}" --ordering rnea --steps "$G/fig05_steps" -o "$G/fig05d_rrr_dag_rnea.svg"
# Fig. 6: the eliminated system R (no fill-in under RNEA) and the Bayes tree.
"$F" matrix "$RRR" "${INV[@]}" --ordering rnea --filled -o "$G/fig06b_rrr_matrix_filled_rnea.svg"
"$F" tree "$RRR" "${INV[@]}" --ordering rnea -o "$G/fig06c_rrr_tree_rnea.svg"
"$F" algorithm "$RRR" "${INV[@]}" --ordering rnea -o "$G/algorithm1_rrr_rnea.txt"
# Fig. 7: forward dynamics under the CRBA (a) and ABA (b) orderings.
"$F" graph "$RRR" "${FWD[@]}" --known -o "$G/fig07_rrr_forward_known.svg"
for o in crba aba; do
  s=$([ $o = crba ] && echo a || echo b)
  "$F" matrix "$RRR" "${FWD[@]}" --ordering $o -o "$G/fig07${s}_rrr_matrix_$o.svg"
  "$F" matrix "$RRR" "${FWD[@]}" --ordering $o --filled -o "$G/fig07${s}_rrr_matrix_filled_$o.svg"
  "$F" dag "$RRR" "${FWD[@]}" --ordering $o -o "$G/fig07${s}_rrr_dag_$o.svg"
done
# Fig. 8: the hybrid-dynamics factor graph.
"$F" graph "$RRR" "${HYB[@]}" --known -o "$G/fig08_rrr_hybrid_known.svg"
# Fig. 9 / 10 and Table III: hybrid dynamics under MD and the CUSTOM ordering.
{
  echo "# MD (minimum degree) elimination ordering of the 3R arm's hybrid dynamics (paper"
  echo "# Table III / Fig. 9), as 'fgdyn plan $RRR --problem hybrid --ordering md' finds it."
  "$F" plan "$RRR" "${HYB[@]}" --ordering md | sed -n 's/^ordering md: //p' | tr -d ' ' | tr ',' '\n'
} > "$G/hybrid_md.txt"
MD=(--ordering md)
CUSTOM=(--ordering-file "$G/hybrid_custom.txt")
for o in md custom; do
  if [ $o = md ]; then n=09; ORD=("${MD[@]}"); else n=10; ORD=("${CUSTOM[@]}"); fi
  "$F" dag "$RRR" "${HYB[@]}" "${ORD[@]}" -o "$G/fig${n}a_rrr_hybrid_dag_$o.svg"
  "$F" matrix "$RRR" "${HYB[@]}" "${ORD[@]}" --filled -o "$G/fig${n}b_rrr_hybrid_matrix_filled_$o.svg"
  "$F" tree "$RRR" "${HYB[@]}" "${ORD[@]}" -o "$G/fig${n}c_rrr_hybrid_tree_$o.svg"
done
{
  echo "Table III: hybrid dynamics of the 3R arm (q̈ known at joint 1, τ at joints 2-3)"
  printf '%-7s %s\n' md "$("$F" plan "$RRR" "${HYB[@]}" "${MD[@]}" | tail -1)"
  printf '%-7s %s\n' md-file "$("$F" plan "$RRR" "${HYB[@]}" --ordering-file "$G/hybrid_md.txt" | tail -1)"
  printf '%-7s %s\n' custom "$("$F" plan "$RRR" "${HYB[@]}" "${CUSTOM[@]}" | tail -1)"
} > "$G/table3.txt"
# Fig. 12: a closed loop — the planar five-bar linkage's factor graph with its loop joint's
# wrench, closure, loop torque and planar wrench factors (library example, no CLI needed).
cargo run --release -q -p fgdyn-viz --example fig12 > "$G/fig12_fivebar_factor_graph.svg"
# The interactive reports: inverse dynamics (RNEA), and hybrid dynamics with CUSTOM next to
# MD and the other orderings.
"$F" explain "$RRR" "${INV[@]}" -o "$G/explain_rrr_inverse.html"
"$F" explain "$RRR" "${HYB[@]}" --ordering-file "$G/hybrid_custom.txt" -o "$G/explain_rrr_hybrid.html"

if [ "${GALLERY_PNG:-0}" = 1 ]; then
  mkdir -p target/gallery-png
  for f in "$G"/fig*.svg; do
    rsvg-convert -w 1400 "$f" -o "target/gallery-png/$(basename "${f%.svg}").png"
  done
fi
echo "gallery: $(find "$G" -type f | wc -l) files in $G"
