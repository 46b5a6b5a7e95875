# shellcheck shell=bash
# Sourced by bench/prior_unseen.sh and bench/prior_bound.sh: one table row per --only evaluation.

# One row from an --only evaluation's labels.csv (columns 6, 11, 12: completion, at rest,
# all given). A label worse than at rest is listed with the completion, at rest and every
# control given (over 'at rest' too where the markers' own controls make that label worse
# than leaving the others at rest), marked "every control nearer" where, over its frames,
# the completion put each control's coordinates not given nearer to what the markers give
# than rest does (controls.csv: completed columns 6-8, markers 9-11): the prior guessed
# better than rest everywhere, and the face came out worse through the regressor.
row() {  # person, spec, labels.csv, controls.csv
  awk -F, -v who="$1" -v spec="$2" '
    FNR == NR { if (FNR > 1) { l = $3; gsub(/"/, "", l); k = l SUBSEP $4
                  for (a = 0; a < 3; ++a) if (index($5, substr("xyz", a + 1, 1)) == 0) { ce[k] += ($(6 + a) - $(9 + a)) ^ 2; re[k] += $(9 + a) ^ 2 } }
                next }
    FNR == 1 { for (k in ce) { split(k, lk, SUBSEP); if (!(lk[1] in farther)) farther[lk[1]] = 0; if (ce[k] > re[k]) farther[lk[1]] = 1 } }
    FNR == 1 { next }
    $1 == "\"(all)\"" { c = $6; r = $11; g = $12; next }
    { if ($6 > $11 + 1e-4) { gsub(/"/, "", $1); worse = worse (worse == "" ? "" : "; ") sprintf("%s %.3f vs %.3f (all given %.3f%s)", $1, $6, $11, $12, ($1 in farther) && !farther[$1] ? "; every control nearer" : "") } }
    END { v = (r - g > 1e-3) ? 100 * (r - c) / (r - g) : 0; if (v > -0.5 && v < 0.5) v = 0;  # no "-0 %"
          gap = (r - g > 1e-3) ? sprintf("%.0f %%", v) : "-";
          printf "| %s | %s | **%.3f** | %.3f | %.3f | %s | %s |\n", who, spec, c, r, g, gap, worse == "" ? "none" : worse }' "$4" "$3"
}
