#!/usr/bin/env bash
# The main job: the paper's experiment on the simulator (three methods on the gate path),
# writing build/report/: report.md, metrics.json, one CSV per method and the PNG plots.
# First the dynamic parameters are identified on the same simulated arm (ffdrive-ident: excite,
# run, identify, validate -> build/ident/); the identified file is the controller's model, and
# the report compares it with the nominal (CAD) and the plant's true parameters.
set -euo pipefail
cd "$(dirname "$0")/.."
out=build/report
mkdir -p "$out"

# The plant seed and payload of the experiment are those of the identification run.
seed=1
payload=3
args=("$@")
for ((i = 0; i < ${#args[@]}; i++)); do
  case "${args[i]}" in
    --seed) seed="${args[i + 1]:-1}" ;;
    --seed=*) seed="${args[i]#--seed=}" ;;
    --payload-kg) payload="${args[i + 1]:-3}" ;;
    --payload-kg=*) payload="${args[i]#--payload-kg=}" ;;
  esac
done

# Identification, cached: rerun only when the tool (its binary) or the seed/payload changed.
ident=build/ident
ident_bin=build/host/host_sim/ffdrive-ident
mkdir -p "$ident"
stamp="$(sha256sum "$ident_bin" | cut -d' ' -f1) seed=$seed payload=$payload"
if [[ -f "$ident/params.ffp" && -f "$ident/stamp" && "$(cat "$ident/stamp")" == "$stamp" ]]; then
  echo "demo: identification unchanged, using $ident/params.ffp"
else
  rm -f "$ident/stamp"
  "$ident_bin" excite --out "$ident/excitation.csv"
  "$ident_bin" run --excitation "$ident/excitation.csv" --out "$ident/ident_data.csv" \
    --seed "$seed" --payload-kg "$payload" --quiet
  "$ident_bin" identify --data "$ident/ident_data.csv" --excitation "$ident/excitation.csv" \
    --out "$ident" --truth-seed "$seed" --payload-kg "$payload"
  # Exit 1 is a validation miss (reported, the demo goes on); 2 is an error.
  rc=0
  "$ident_bin" validate --params "$ident/params.ffp" --out "$ident" --seed "$seed" \
    --payload-kg "$payload" --no-tracking || rc=$?
  if [[ $rc -eq 1 ]]; then
    echo "demo: WARNING: identified model misses the gate-path limits ($ident/validation.json)"
  elif [[ $rc -ne 0 ]]; then
    exit "$rc"
  fi
  echo "$stamp" > "$ident/stamp"
fi

# --out explicitly: a hand run of ffdrive-sim writes elsewhere (its default, build/sim-run).
build/host/host_sim/ffdrive-sim --method all --params "$ident/params.ffp" --out "$out" "$@"
# Debian's python3 carries numpy and matplotlib (a python3 earlier on PATH may not).
/usr/bin/python3 scripts/plot_report.py "$out"
echo "demo: report in $out/report.md, plots in $out/*.png; identification in $ident/"
