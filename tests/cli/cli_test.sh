#!/bin/sh
# The five host programs' command lines (host_sim/include/ffdrive/sim/cli.hpp, docs/programs.md).
# Usage: cli_test.sh CASE BIN_DIR SOURCE_DIR WORK_DIR
#   help          every program's --help (and each ffdrive-ident command's) exits 0, lists its options
#   version       --version prints "PROGRAM VERSION (commit HASH)", HASH a commit of SOURCE_DIR
#   errors        an unknown option, a value out of range, a missing value: exit 2, "PROGRAM: error:"
#   opt_equals    --opt=value works as --opt value
#   inputs_first  a bad input is refused before anything is written to --out
#   reproduces    the command report.md records reruns the run: the same bytes (label sim)
#   payload       --payload-kg 0 for plant and controller, --controller-payload-kg alone (label sim)
set -u
case_name=$1
bin=$2
src=$3
work=$4
failures=0
check() {  # check NAME STATUS [DETAIL]
  if [ "$2" -eq 0 ]; then echo "PASS $1"; else echo "FAIL $1${3:+: $3}"; failures=$((failures + 1)); fi
}
rm -rf "$work"
mkdir -p "$work"
out="$work/stdout"
err="$work/stderr"
run() { "$@" > "$out" 2> "$err"; }
one_line() { tr '\n' ' ' < "$1" | cut -c1-400; }

# Every option of each program (and command); --help must list each.
sim_opts="--method --points --path --payload-kg --controller-payload-kg --seed --scalar --speed-scale --out --params --quiet --help --version"
plant_opts="--can --points --path --seed --payload-kg --rigid --excitation --torque-actual --stuck-encoder --block-joint --command-timeout --idle-timeout-s --out --help --version"
fw_opts="--can --inproc --merge --decode --bus-load --mode --method --points --path --scalar --commands --no-auto-enable --duration-s --settle-s --after-stop-s --feedback-timeout --deadline-us --payload-kg --params --seed --out --quiet --help --version"
canfault_opts="--a --b --loss --burst-every --burst-len --delay-ms --delay-p --dup --reorder --seed --max-s --report --help --version"
uart_bridge_opts="--serial --can --max-s --report --help --version"
ident_opts="excite run identify validate header all --help --version"
excite_opts="--out --harmonics --base-hz --periods --iterations --seed --help"
run_opts="--excitation --out --seed --payload-kg --method --torque-noise --can --quiet --help"
identify_opts="--data --out --cutoff-hz --decimation --truth-seed --payload-kg --excitation --help"
validate_opts="--params --out --seed --payload-kg --cutoff-hz --no-tracking --help"
header_opts="--params --out --help"
all_opts="--out --seed --iterations --quiet --no-tracking --help"

lists_all() {  # lists_all NAME OPTIONS...: each option starts a help line ("  --opt" or "  cmd")
  name=$1
  shift
  missing=""
  for o in "$@"; do
    grep -qE "^  (-h,)?$o( |,|\$)" "$out" || missing="$missing $o"
  done
  check "$name --help lists every option" "$([ -z "$missing" ]; echo $?)" "missing:$missing"
}

valid_params="$src/tests/fuzz/corpus/param_file/valid"
bad_params="$src/tests/fuzz/corpus/param_file/bit_flipped"

case "$case_name" in
help)
  for p in sim plant fw canfault uart-bridge; do
    run "$bin/ffdrive-$p" --help
    check "ffdrive-$p --help exits 0" $? "$(one_line "$err")"
    eval "lists_all ffdrive-$p \$$(echo "$p" | tr - _)_opts"
    grep -q "^Exit status: 0 ok; 1 " "$out"
    check "ffdrive-$p --help documents the exit status" $?
    run "$bin/ffdrive-$p" -h
    check "ffdrive-$p -h exits 0" $?
  done
  run "$bin/ffdrive-ident" --help
  check "ffdrive-ident --help exits 0" $? "$(one_line "$err")"
  lists_all ffdrive-ident $ident_opts
  for c in excite run identify validate header all; do
    run "$bin/ffdrive-ident" $c --help
    check "ffdrive-ident $c --help exits 0" $? "$(one_line "$err")"
    eval "lists_all 'ffdrive-ident $c' \$${c}_opts"
    cp "$out" "$work/help_$c"
    run "$bin/ffdrive-ident" help $c
    cmp -s "$out" "$work/help_$c"
    check "ffdrive-ident help $c is ffdrive-ident $c --help" $?
  done
  # Ranges and defaults are in the help.
  run "$bin/ffdrive-sim" --help
  tr '\n' ' ' < "$out" | tr -s ' ' | grep -q -- "--payload-kg KG .*\[0, 10\]; default 3"
  check "ffdrive-sim --help: --payload-kg with its range and default" $? "$(grep -A1 payload-kg "$out" | tr '\n' ' ')"
  tr '\n' ' ' < "$out" | tr -s ' ' | grep -q -- "--speed-scale K .*\[0.05, 1\]; default 1"
  check "ffdrive-sim --help: --speed-scale with its lower bound" $?
  grep -q "default build/sim-run" "$out"
  check "ffdrive-sim --help: the default --out is not the demo's build/report" $?
  run "$bin/ffdrive-ident" identify --help
  tr '\n' ' ' < "$out" | tr -s ' ' | grep -q -- "--decimation N .*whole number in \[1, 100\]; default 10"
  check "ffdrive-ident identify --help: --decimation with its range and default" $?
  ;;
version)
  for p in sim ident plant fw canfault uart-bridge; do
    run "$bin/ffdrive-$p" --version
    check "ffdrive-$p --version exits 0" $? "$(one_line "$err")"
    line=$(cat "$out")
    echo "$line" | grep -qE "^ffdrive-$p [0-9]+\.[0-9]+ \(commit ([0-9a-f]{12}(-dirty)?|unknown)\)\$"
    check "ffdrive-$p --version is 'PROGRAM VERSION (commit HASH)'" $? "$line"
    hash=$(echo "$line" | sed -n 's/.*(commit \([0-9a-f]*\).*/\1/p')
    if git -C "$src" rev-parse --git-dir > /dev/null 2>&1; then
      git -C "$src" cat-file -e "${hash}^{commit}" 2> /dev/null
      check "ffdrive-$p --version names a commit of this checkout" $? "$line"
    fi
  done
  want=$(sed -n 's/.*kVersionMajor = \([0-9]*\);.*/\1/p' "$src/firmware/include/ffdrive/version.hpp").$(sed -n 's/.*kVersionMinor = \([0-9]*\);.*/\1/p' "$src/firmware/include/ffdrive/version.hpp")
  run "$bin/ffdrive-sim" --version
  grep -q "^ffdrive-sim $want " "$out"
  check "the version is the core's ($want, ffdrive/version.hpp)" $? "$(cat "$out")"
  ;;
errors)
  refused() {  # refused NAME PROGRAM ARGS...: exit 2, "PROGRAM: error:" first, the --help hint
    name=$1
    prog=$2
    shift 2
    run "$bin/$prog" "$@"
    rc=$?
    check "$name: exit 2" "$([ $rc -eq 2 ]; echo $?)" "exit $rc; $(one_line "$err")"
    head -n 1 "$err" | grep -q "^$prog: error: "
    check "$name: '$prog: error: ...'" $? "$(one_line "$err")"
    grep -q -- "--help" "$err"
    check "$name: the hint to run --help" $? "$(one_line "$err")"
  }
  for p in sim ident plant fw canfault uart-bridge; do
    refused "ffdrive-$p --bogus" ffdrive-$p --bogus
  done
  refused "ffdrive-sim --payload-kg 11" ffdrive-sim --payload-kg 11
  grep -q -- "--payload-kg: 11 is not in \[0, 10\]" "$err"
  check "ffdrive-sim --payload-kg 11 names the option and its range" $? "$(one_line "$err")"
  refused "ffdrive-sim --speed-scale 0.000001" ffdrive-sim --speed-scale 0.000001
  refused "ffdrive-sim --seed -1" ffdrive-sim --seed -1
  refused "ffdrive-sim --seed 0x10" ffdrive-sim --seed 0x10
  refused "ffdrive-sim --payload-kg nan" ffdrive-sim --payload-kg nan
  refused "ffdrive-sim --method fast" ffdrive-sim --method fast
  refused "ffdrive-sim --out (no value)" ffdrive-sim --out
  refused "ffdrive-ident (no command)" ffdrive-ident
  refused "ffdrive-ident bogus" ffdrive-ident bogus
  refused "ffdrive-ident excite --harmonics 21" ffdrive-ident excite --out "$work/e.csv" --harmonics 21
  grep -q "ffdrive-ident excite --help" "$err"
  check "ffdrive-ident excite: the hint names the command's --help" $? "$(one_line "$err")"
  refused "ffdrive-ident run without --excitation" ffdrive-ident run --out "$work/d.csv"
  refused "ffdrive-plant --seed 5000000000" ffdrive-plant --can vcan0 --seed 5000000000
  refused "ffdrive-plant --block-joint 7" ffdrive-plant --can vcan0 --block-joint 7
  refused "ffdrive-plant --block-joint 2 --rigid" ffdrive-plant --can vcan0 --block-joint 2 --rigid
  refused "ffdrive-plant --stuck-encoder 7@1" ffdrive-plant --can vcan0 --stuck-encoder 7@1
  refused "ffdrive-plant without --can" ffdrive-plant
  refused "ffdrive-fw --deadline-us 5" ffdrive-fw --inproc --deadline-us 5
  refused "ffdrive-fw without a mode" ffdrive-fw
  refused "ffdrive-fw --can and --inproc" ffdrive-fw --can vcan0 --inproc
  refused "ffdrive-fw --commands without --duration-s" ffdrive-fw --inproc --commands
  refused "ffdrive-canfault --loss 2" ffdrive-canfault --a x --b y --loss 2
  refused "ffdrive-canfault --burst-len >= --burst-every" ffdrive-canfault --a x --b y --burst-every 2 --burst-len 2
  refused "ffdrive-canfault without --b" ffdrive-canfault --a x
  refused "ffdrive-uart-bridge without --can" ffdrive-uart-bridge --serial unix:x
  refused "ffdrive-uart-bridge --serial tcp:nohost" ffdrive-uart-bridge --serial tcp:nohost --can vcan0
  grep -q -- "--serial: " "$err"
  check "ffdrive-uart-bridge --serial tcp:nohost names the option" $? "$(one_line "$err")"
  ;;
opt_equals)
  run "$bin/ffdrive-ident" header --params="$valid_params" --out="$work/eq.hpp"
  check "ffdrive-ident header --params=FILE --out=FILE exits 0" $? "$(one_line "$err")"
  run "$bin/ffdrive-ident" header --params "$valid_params" --out "$work/space.hpp"
  check "ffdrive-ident header --params FILE --out FILE exits 0" $? "$(one_line "$err")"
  cmp -s "$work/eq.hpp" "$work/space.hpp"
  check "both forms write the same header" $?
  run "$bin/ffdrive-sim" --points="$work/no such.csv" --out="$work/o"
  grep -q "no such.csv" "$err"
  check "ffdrive-sim --points=FILE takes FILE" $? "$(one_line "$err")"
  run "$bin/ffdrive-sim" --payload-kg=12
  grep -q -- "--payload-kg: 12 is not" "$err"
  check "ffdrive-sim --payload-kg=12 is checked as 12" $? "$(one_line "$err")"
  run "$bin/ffdrive-fw" --bus-load --quiet
  cp "$out" "$work/bus1"
  run "$bin/ffdrive-fw" --bus-load=true
  cmp -s "$out" "$work/bus1"
  check "ffdrive-fw --bus-load=true is --bus-load" $? "$(one_line "$err")"
  ;;
inputs_first)
  not_written() {  # not_written NAME DIR PROGRAM ARGS...: exit 2 and DIR not created
    name=$1
    dir=$2
    prog=$3
    shift 3
    run "$bin/$prog" "$@"
    rc=$?
    check "$name: exit 2" "$([ $rc -eq 2 ]; echo $?)" "exit $rc; $(one_line "$err")"
    head -n 1 "$err" | grep -q "^$prog: error: "
    check "$name: '$prog: error: ...'" $? "$(one_line "$err")"
    test ! -e "$dir"
    check "$name: nothing written ($dir not created)" $?
  }
  printf 'name,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg\np3,1,2\n' > "$work/bad.csv"
  not_written "ffdrive-sim, a corrupt --params" "$work/o1" ffdrive-sim --params "$bad_params" --out "$work/o1" --quiet
  not_written "ffdrive-sim, a malformed --points" "$work/o2" ffdrive-sim --points "$work/bad.csv" --out "$work/o2" --quiet
  not_written "ffdrive-sim, an unknown point in --path" "$work/o3" ffdrive-sim --path p3,nope --out "$work/o3" --quiet
  not_written "ffdrive-ident validate, a corrupt --params" "$work/o4" ffdrive-ident validate --params "$bad_params" --out "$work/o4"
  # CRC-valid but no arm (link 3 without mass): the loader's plausibility message, exit 2.
  implausible="$src/tests/fuzz/corpus/param_file/zero_mass"
  msg="zero_mass: parameter file implausible: link 3 mass 0 kg (must be > 0)"
  not_written "ffdrive-sim, an implausible --params" "$work/o9" ffdrive-sim --params "$implausible" --out "$work/o9" --quiet
  grep -qF "$msg" "$err"
  check "ffdrive-sim, an implausible --params: the loader's message" $? "$(one_line "$err")"
  not_written "ffdrive-ident validate, an implausible --params" "$work/o10" ffdrive-ident validate --params "$implausible" --out "$work/o10"
  grep -qF "$msg" "$err"
  check "ffdrive-ident validate, an implausible --params: the loader's message" $? "$(one_line "$err")"
  not_written "ffdrive-fw --inproc, a corrupt --params" "$work/o21" ffdrive-fw --inproc --params "$bad_params" --out "$work/o21" --quiet
  not_written "ffdrive-fw --inproc, an implausible --params" "$work/o22" ffdrive-fw --inproc --params "$implausible" --out "$work/o22" --quiet
  grep -qF "$msg" "$err"
  check "ffdrive-fw --inproc, an implausible --params: the loader's message" $? "$(one_line "$err")"
  not_written "ffdrive-ident header, an implausible --params" "$work/o11" ffdrive-ident header --params "$implausible" --out "$work/o11"
  not_written "ffdrive-ident identify, a missing --data" "$work/o5" ffdrive-ident identify --data "$work/none.csv" --out "$work/o5"
  not_written "ffdrive-plant, a malformed --points" "$work/o6" ffdrive-plant --can ffdrive-none0 --points "$work/bad.csv" --out "$work/o6"
  not_written "ffdrive-fw, an unknown point in --path" "$work/o7" ffdrive-fw --can ffdrive-none0 --path p3,nope --out "$work/o7" --quiet
  not_written "ffdrive-fw --inproc, a malformed --points" "$work/o8" ffdrive-fw --inproc --points "$work/bad.csv" --out "$work/o8" --quiet
  ;;
reproduces)
  # A run with non-default options and relative paths (one with a space, to be quoted), from
  # its own working directory.
  w1="$work/run dir"
  mkdir -p "$w1/in"
  cp "$src/host_sim/data/gate_points.csv" "$w1/in/my points.csv"
  cp "$valid_params" "$w1/in/model.ffp"
  (cd "$w1" && "$bin/ffdrive-sim" --method=complete --params in/model.ffp --points "in/my points.csv" \
     --path p3,p7,p8,p5 --seed 7 --payload-kg=2.5 --scalar double --speed-scale 0.8 --out A --quiet \
     > "$work/run1.out" 2> "$work/run1.err")
  rc=$?
  check "ffdrive-sim with non-default options exits 0" $rc "exit $rc; $(one_line "$work/run1.err")"
  a="$w1/A"
  grep -q "planned [0-9]* runs* of [0-9]* ticks" "$work/run1.out"
  check "the planned length is printed before the runs" $? "$(one_line "$work/run1.out")"
  grep -qF -- "--method=complete --params in/model.ffp --points 'in/my points.csv' --path p3,p7,p8,p5 --seed 7 --payload-kg=2.5 --scalar double --speed-scale 0.8 --out A --quiet" "$a/report.md"
  check "report.md records the exact command line, shell-quoted" $?
  commit=$("$bin/ffdrive-sim" --version | sed -n 's/.*(commit \(.*\))$/\1/p')
  grep -qF "(commit $commit)" "$a/report.md"
  check "report.md records the commit ($commit)" $?
  crc=$(python3 -c "import sys, zlib; print('0x%08x' % zlib.crc32(open(sys.argv[1], 'rb').read()))" "$w1/in/model.ffp")
  grep -q "| parameter file | \`in/model.ffp\` | 800 | $crc |" "$a/report.md"
  check "report.md names the parameter file and its CRC-32 ($crc)" $? "$(grep 'parameter file |' "$a/report.md")"
  for f in complete.csv complete_nominal.csv complete_truth.csv metrics.json; do
    crc=$(python3 -c "import sys, zlib; print('0x%08x' % zlib.crc32(open(sys.argv[1], 'rb').read()))" "$a/$f")
    grep -q "| \`$f\` | .* | $crc |" "$a/report.md" && grep -q "\"name\": \"$f\".*\"crc32\": \"$crc\"" "$a/manifest.json"
    check "the manifest (report.md, manifest.json) lists $f with its CRC-32" $?
  done
  # The recorded command as it is, from a scratch directory, after the first output was moved.
  cmd=$(awk '/^The same from any directory/ { f = 1 } f && /^```sh$/ { getline; print; exit }' "$a/report.md")
  test -n "$cmd"
  check "report.md has a command that reruns the run from any directory" $?
  mv "$a" "$w1/A.first"
  mkdir -p "$work/scratch"
  (cd "$work/scratch" && sh -c "$cmd" > "$work/run2.out" 2> "$work/run2.err")
  rc=$?
  check "the recorded command runs from a scratch directory" $rc "exit $rc; $(one_line "$work/run2.err")"
  for f in metrics.json complete.csv complete_nominal.csv complete_truth.csv report.md manifest.json; do
    cmp -s "$w1/A.first/$f" "$a/$f"
    check "the rerun's $f is byte-identical" $?
  done
  # The same folder, another run: the outputs the new run does not write are removed, and the
  # plot script reads the manifest only and names a stray file.
  echo "mine" > "$a/notes.txt"
  (cd "$w1" && "$bin/ffdrive-sim" --method pd --seed 7 --speed-scale 0.8 --out A --quiet \
     > "$work/run3.out" 2> "$work/run3.err")
  check "a second run into the same --out exits 0" $? "$(one_line "$work/run3.err")"
  test ! -e "$a/complete.csv" && test ! -e "$a/complete_truth.csv" && test -e "$a/pd.csv" && test -e "$a/notes.txt"
  check "the earlier run's CSVs are removed, other files kept" $? "$(ls "$a" | tr '\n' ' ')"
  grep -q "removed an earlier run's outputs" "$work/run3.out"
  check "the removal is reported" $?
  if /usr/bin/python3 -c "import matplotlib, numpy" 2> /dev/null; then
    /usr/bin/python3 "$src/scripts/plot_report.py" "$a" > "$work/plot.out" 2> "$work/plot.err"
    check "plot_report.py on the manifest exits 0" $? "$(one_line "$work/plot.err")"
    grep -q "warning: .*notes.txt is not a file of this run" "$work/plot.err"
    check "plot_report.py warns about the stray notes.txt" $? "$(one_line "$work/plot.err")"
    echo "x" >> "$a/pd.csv"
    /usr/bin/python3 "$src/scripts/plot_report.py" "$a" > "$work/plot2.out" 2> "$work/plot2.err"
    test $? -ne 0 && grep -q "changed since the run" "$work/plot2.err"
    check "plot_report.py refuses a CSV that differs from the manifest" $? "$(one_line "$work/plot2.err")"
  fi
  ;;
payload)
  # --payload-kg sets the plant's and the controller's payload; --controller-payload-kg only
  # the controller's, and the report then opens with the mismatch.
  "$bin/ffdrive-sim" --payload-kg 0 --out "$work/P0" --quiet > "$work/p0.out" 2> "$work/p0.err"
  rc=$?
  check "ffdrive-sim --payload-kg 0 exits 0" $rc "exit $rc; $(one_line "$work/p0.err")"
  sed -n 3p "$work/P0/report.md" | grep -q "^Payload: controller and plant both 0 kg\.$"
  check "at --payload-kg 0 the report opens with both payloads 0 kg" $? "$(sed -n 3p "$work/P0/report.md")"
  /usr/bin/python3 - "$work/P0/metrics.json" > "$work/p0.cmp" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))["methods"]
c, g = m["complete"]["max_abs_error_rad"], m["gravity"]["max_abs_error_rad"]
print(" ".join("J%d %.4f/%.4f" % (j + 1, c[j], g[j]) for j in range(3)))
sys.exit(0 if all(c[j] < g[j] for j in range(3)) else 1)
PY
  check "at 0 kg complete's max error is below gravity's on J1-J3 (complete/gravity rad)" $? "$(cat "$work/p0.cmp")"
  echo "  complete/gravity max |e| at 0 kg: $(cat "$work/p0.cmp")"
  "$bin/ffdrive-sim" --payload-kg 0 --controller-payload-kg 3 --method complete \
    --out "$work/P0C3" --quiet > "$work/p03.out" 2> "$work/p03.err"
  rc=$?
  check "ffdrive-sim --payload-kg 0 --controller-payload-kg 3 exits 0" $rc "exit $rc; $(one_line "$work/p03.err")"
  sed -n 3p "$work/P0C3/report.md" | grep -q "^\*\*Payload mismatch: the controller is told 3 kg at [0-9.]* mm from the flange, the plant carries 0 kg\.\*\*"
  check "with only the plant at 0 kg the report opens with the payload mismatch" $? "$(sed -n 3p "$work/P0C3/report.md" | cut -c1-200)"
  grep -q "the controller is told 3.00 kg (the plant carries 0.00 kg)" "$work/p03.out"
  check "ffdrive-sim says so before the run" $? "$(one_line "$work/p03.out")"
  run "$bin/ffdrive-sim" --params "$src/tests/fuzz/corpus/param_file/format_v1" --controller-payload-kg 1 --out "$work/L"
  rc=$?
  test $rc -eq 2 && grep -q "^ffdrive-sim: error: --controller-payload-kg: .*lumped" "$err" && test ! -e "$work/L"
  check "--controller-payload-kg with a lumped (format-1) file: exit 2 before --out" $? "exit $rc; $(one_line "$err")"
  ;;
*)
  echo "cli_test: unknown case '$case_name'" >&2
  exit 2
  ;;
esac
echo "cli $case_name: $failures failed"
[ $failures -eq 0 ]
