#!/usr/bin/env python3
"""Mutation run of the safety and dynamics code (docs/reliability.md, "Mutation run").

Each mutation below is one file, an exact original text and its replacement: a fault's raise
removed, a limit's comparison dropped, the category-0 power cut or the slew limit disabled, a
sign flipped in the RNEA or the friction. For each, in a scratch copy of the source tree (never
in the working tree), the script applies the replacement, rebuilds the mutation's tests
incrementally (one build tree, reused; ccache), runs them, records KILLED (which tests went red,
and their first failing cases) or SURVIVED, and restores the original text. Before the first
mutation the same tests must pass on the unmutated copy; at the end the copy must again equal
the working tree and the working tree must be as it was.

An original text that does not occur exactly once in its file stops the run before anything is
built (so the list cannot rot silently); `--check` does only that (CTest: unit.mutation_list).

Usage (from anywhere in the source tree):
  scripts/mutate.py                 every mutation, its own test set
  scripts/mutate.py --only NAME..   the named mutations
  scripts/mutate.py --all-unit      per mutation the whole unit label and the fast sim tests
                                    (rebuilds the simulator library each time: ~15 min each)
  scripts/mutate.py --check         the list against the tree, nothing built
  scripts/mutate.py --list          the names
Builds and tests run under `nice -n 19` with -j2 (JOBS to change it). The table is printed and
written to build/mutate/report.md; the exit status is 0 only if every mutation was killed.
"""

import argparse
import dataclasses
import os
import re
import shutil
import subprocess
import sys
import time

CONTROLLER = "firmware/include/ffdrive/control/controller.hpp"
RNEA = "firmware/include/ffdrive/robot/rnea.hpp"

# The tests a mutation of each file is run against: unit tests of the controller and the
# dynamics that link only the core and Simbody's rigid chain (tests/CMakeLists.txt,
# FFDRIVE_CORE_UNIT_TESTS), so a mutation rebuilds two test programs (one per core), not the
# simulator library: about 80 s a mutation on two cores, where the whole unit label would
# rebuild some thirty programs and the library.
CONTROL_TESTS = ["unit.control_safety_test", "unit.control_model_error_test"]
DYNAMICS_TESTS = ["unit.robot_rnea_test", "unit.control_model_error_test"]
# --all-unit: every unit test and these sim tests (the fast ones on the controller's reactions).
SIM_TESTS = ["sim.fault_injection_test"]


@dataclasses.dataclass
class Mutation:
    name: str
    what: str
    path: str
    original: str
    replacement: str
    tests: list


def M(name, what, path, original, replacement):
    return Mutation(name, what, path, original, replacement,
                    CONTROL_TESTS if path == CONTROLLER else DYNAMICS_TESTS)


MUTATIONS = [
    # Each fault's raise.
    M("watchdog", "no kWatchdog raise", CONTROLLER,
      "raise(Fault::kWatchdog);", "{}"),
    M("position_low", "no lower position limit", CONTROLLER,
      "q < config_.q_min_rad(j) - config_.position_margin_rad(j) ||", "false ||"),
    M("position_high", "no upper position limit", CONTROLLER,
      "q > config_.q_max_rad(j) + config_.position_margin_rad(j)) {", "false) {"),
    M("velocity", "no kVelocityLimit raise", CONTROLLER,
      "raise(Fault::kVelocityLimit);", "{}"),
    M("following_pos", "no following error for e > 0", CONTROLLER,
      "(e > config_.max_following_error_rad(j) ||", "(false ||"),
    M("following_neg", "no following error for e < 0", CONTROLLER,
      "-e > config_.max_following_error_rad(j)))", "false))"),
    M("encoder_read", "encoder read error not a fault", CONTROLLER,
      "if (!encoders_ok_ || implausible)", "if (implausible)"),
    M("encoder_jump", "repeated implausible readings never latch", CONTROLLER,
      "if (++glitch_run_[j] >= 2u)", "if (++glitch_run_[j] >= 0xFFFFFFFFu)"),
    M("encoder_stuck", "no stuck-counter check", CONTROLLER,
      "if (zero_run_[j] >= config_.stuck_ticks &&",
      "if (false && zero_run_[j] >= config_.stuck_ticks &&"),
    M("encoder_stuck_unpowered", "stuck check also while no torque (brakes stop joints dead)",
      CONTROLLER, "if (total == 0 && produced_torque_) {", "if (total == 0) {"),
    M("drive_fault", "no kDriveFault raise", CONTROLLER,
      "raise(Fault::kDriveFault);", "{}"),
    M("queue_underflow", "no kQueueUnderflow raise", CONTROLLER,
      "raise(Fault::kQueueUnderflow);", "{}"),
    M("non_finite", "no kNonFinite raise (the NaN still zeroed)", CONTROLLER,
      "raise(Fault::kNonFinite);", "{}"),
    # The reactions.
    M("cat0_power_cut", "category 0 leaves the power stage on", CONTROLLER,
      "const bool cat0 = status_.state == State::kFault",
      "const bool cat0 = false && status_.state == State::kFault"),
    M("slew_up", "no slew limit on a rising command", CONTROLLER,
      "if (t > prev + rate) {", "if (false) {"),
    M("slew_down", "no slew limit on a falling command (torque removal a step)", CONTROLLER,
      "} else if (t < prev - rate) {", "} else if (false) {"),
    # The dynamics: signs in the RNEA and the friction.
    M("rnea_gravity", "gravity sign in the feedforward's gravity chain", RNEA,
      "Vec3<S> vd_g_prev = -m.gravity_m_s2;", "Vec3<S> vd_g_prev = m.gravity_m_s2;"),
    M("rnea_centripetal", "w x (w x p) -> w x (p x w) in the velocity chain", RNEA,
      "w_prev.cross(w_prev.cross(p)) + vd_c_prev", "w_prev.cross(p.cross(w_prev)) + vd_c_prev"),
    M("friction_viscous", "viscous friction sign", RNEA,
      "return m.coulomb_Nm(i) * c + m.viscous_Nms_per_rad(i) * v + m.stribeck_Nm(i) * s;",
      "return m.coulomb_Nm(i) * c - m.viscous_Nms_per_rad(i) * v + m.stribeck_Nm(i) * s;"),
    M("friction_coulomb", "Coulomb friction sign", RNEA,
      "return m.coulomb_Nm(i) * c + m.viscous_Nms_per_rad(i) * v + m.stribeck_Nm(i) * s;",
      "return -m.coulomb_Nm(i) * c + m.viscous_Nms_per_rad(i) * v + m.stribeck_Nm(i) * s;"),
    # More of the same code.
    M("reference_invalid", "no kReferenceInvalid raise", CONTROLLER,
      "raise(Fault::kReferenceInvalid);", "{}"),
    M("encoder_glitch", "no implausible-step check (spikes pass)", CONTROLLER,
      "const bool glitch = first_read_done_ &&", "const bool glitch = false && first_read_done_ &&"),
    M("cat0_torque_off", "a category-0 fault does not remove the torque", CONTROLLER,
      "status_.fault_torque_off = true;  // power stage off at once", "{}"),
    M("torque_limit", "no upper torque limit", CONTROLLER,
      "if (t > lim) {", "if (false) {"),
    M("hold_torque_off", "a category-1 hold never ends in torque off", CONTROLLER,
      "} else if (persisting_causes() != 0u) {", "} else if (false) {"),
    M("clear_while_active", "clear-fault accepted while the cause is present", CONTROLLER,
      "if (status_.state == State::kFault && active_causes() != 0u) {", "if (false) {"),
    M("coast_after_watchdog", "the estimate keeps coasting after the watchdog latched", CONTROLLER,
      "if (status_.stale_ticks <= config_.watchdog_ticks) {", "if (true) {"),
    M("rnea_coriolis", "(R^T w) x qd z sign in the velocity chain", RNEA,
      "d.wd_c[i].x() += w_in.y() * qd(e);", "d.wd_c[i].x() -= w_in.y() * qd(e);"),
    M("rnea_first_moment", "h x vd -> vd x h in the inertial chain", RNEA,
      "d.n_a[i] = inertia * d.wd_a[i] + h.cross(d.vd_a[i]);",
      "d.n_a[i] = inertia * d.wd_a[i] + d.vd_a[i].cross(h);"),
    M("rnea_gyroscopic", "w x (I w) -> (I w) x w", RNEA,
      "d.n_c[i] = inertia * d.wd_c[i] + w.cross(inertia * w) + h.cross(d.vd_c[i]);",
      "d.n_c[i] = inertia * d.wd_c[i] + (inertia * w).cross(w) + h.cross(d.vd_c[i]);"),
    M("rnea_gravity_moment", "p x f -> f x p carrying the gravity chain inward", RNEA,
      "d.n_g[k] += r * d.n_g[k + 1] + p.cross(fg);", "d.n_g[k] += r * d.n_g[k + 1] + fg.cross(p);"),
    M("rnea_pass_moment", "h x vd -> vd x h in the full pass (G(q), M(q))", RNEA,
      "d.n[i] = inertia * d.wd[i] + d.w[i].cross(inertia * d.w[i]) + h.cross(d.vd[i]);",
      "d.n[i] = inertia * d.wd[i] + d.w[i].cross(inertia * d.w[i]) + d.vd[i].cross(h);"),
    M("armature", "armature N^2 J_m sign in the inertial term", RNEA,
      "d.terms.inertial(e) = d.n_a[k].z() + m.armature_kgm2(e) * qdd(e);",
      "d.terms.inertial(e) = d.n_a[k].z() - m.armature_kgm2(e) * qdd(e);"),
    # The DH-structured recursion the controller's tick runs (inverse_dynamics, gravity, the
    # complete chain); the entries above mutate the generic recursion, which stays the
    # reference the DH one is checked against and serves the split terms and M(q).
    M("dh_gravity", "gravity sign at the base of the DH chain", RNEA,
      "ch.vd = rot_t<kT>(Vec3<S>(-m.gravity_m_s2), c, s);",
      "ch.vd = rot_t<kT>(Vec3<S>(m.gravity_m_s2), c, s);"),
    M("dh_first_moment", "h x vd -> vd x h in the DH chain", RNEA,
      "      n = h.cross(vd);", "      n = vd.cross(h);"),
    M("dh_gyroscopic", "w x (I w) sign in the DH chain", RNEA,
      "      n += w.cross(inertia * w);", "      n -= w.cross(inertia * w);"),
    M("dh_centripetal", "w x (w x h) sign in the DH chain's force", RNEA,
      "        f += w.cross(w.cross(h));", "        f -= w.cross(w.cross(h));"),
    M("dh_moment_carry", "p x f sign carrying the child's force inward in the DH chain", RNEA,
      "      add_p_cross_b<kMask>(d.n[I], m.kin.origin_m[I + 1], fc);",
      "      add_p_cross_b<kMask>(d.n[I], m.kin.origin_m[I + 1], Vec3<S>(-fc));"),
    M("friction_sign", "the smooth sign of Coulomb and breakaway (also the regressor)", RNEA,
      "coulomb = math::friction_sign(qd, m.smoothing_velocity_sq(i), m.inv_smoothing_velocity(i));",
      "coulomb = -math::friction_sign(qd, m.smoothing_velocity_sq(i), m.inv_smoothing_velocity(i));"),
]


def die(msg):
    print(f"mutate: {msg}", file=sys.stderr)
    sys.exit(2)


def check_list(root, mutations):
    names = set()
    for m in mutations:
        if m.name in names:
            die(f"mutation name {m.name} twice")
        names.add(m.name)
        path = os.path.join(root, m.path)
        if not os.path.exists(path):
            die(f"{m.name}: {m.path} does not exist")
        n = open(path, encoding="utf-8").read().count(m.original)
        if n != 1:
            die(f"{m.name}: the original text occurs {n} times in {m.path} (must be exactly "
                f"once; update the list): {m.original!r}")
        if m.original == m.replacement:
            die(f"{m.name}: the replacement is the original")


def tracked_files(root):
    out = subprocess.run(["git", "-C", root, "ls-files", "-z", "--cached", "--others",
                          "--exclude-standard"], check=True, capture_output=True).stdout
    return sorted(f for f in out.decode().split("\0") if f and os.path.isfile(os.path.join(root, f)))


def sync_tree(root, scratch, files):
    """Makes scratch hold exactly `files` of root, copying only what differs (mtimes of equal
    files kept, so the reused build tree rebuilds only what changed)."""
    keep = set(files)
    for f in files:
        src, dst = os.path.join(root, f), os.path.join(scratch, f)
        if os.path.exists(dst) and open(src, "rb").read() == open(dst, "rb").read():
            continue
        os.makedirs(os.path.dirname(dst), exist_ok=True)
        shutil.copy2(src, dst)
    for d, dirs, names in os.walk(scratch):
        rel = os.path.relpath(d, scratch)
        if rel == "build" or rel.startswith("build" + os.sep):
            dirs[:] = []
            continue
        for n in names:
            r = os.path.normpath(os.path.join(rel, n))
            if r not in keep:
                os.remove(os.path.join(d, n))


def same_tree(root, scratch, files):
    return [f for f in files
            if open(os.path.join(root, f), "rb").read()
            != open(os.path.join(scratch, f), "rb").read()]


def run(cmd, cwd, log):
    with open(log, "a") as out:
        out.write("$ " + " ".join(cmd) + "\n")
        out.flush()
        return subprocess.run(cmd, cwd=cwd, stdout=out, stderr=subprocess.STDOUT).returncode


def build(scratch, targets, jobs, log):
    cmd = ["nice", "-n", "19", "cmake", "--build", "build/host", "-j", str(jobs)]
    if targets:
        cmd += ["--target"] + targets
    return run(cmd, scratch, log)


def run_tests(scratch, tests, labels, jobs, log):
    """Runs the tests; returns (failed test names, failing gtest cases)."""
    failed_log = os.path.join(scratch, "build/host/Testing/Temporary/LastTestsFailed.log")
    if os.path.exists(failed_log):
        os.remove(failed_log)
    out_file = log + ".ctest"
    cmd = ["nice", "-n", "19", "ctest", "--test-dir", "build/host", "-j", str(jobs),
           "--output-on-failure", "--timeout", "600"]
    if tests:
        cmd += ["-R", "^(" + "|".join(re.escape(t) for t in tests) + ")$"]
    for label in labels:
        cmd += ["-L", label]
    if labels:
        cmd += ["-E", "^sim\\.demo_from_clone$"]
    with open(out_file, "w") as out:
        rc = subprocess.run(cmd, cwd=scratch, stdout=out, stderr=subprocess.STDOUT).returncode
    text = open(out_file, encoding="utf-8", errors="replace").read()
    with open(log, "a") as out:
        out.write(text)
    failed = []
    if os.path.exists(failed_log):
        for line in open(failed_log):
            if ":" in line:
                failed.append(line.strip().split(":", 1)[1])
    if rc != 0 and not failed:
        failed.append("(ctest exit %d)" % rc)
    if "No tests were found" in text:
        failed.append("(no tests found)")
    cases = []
    for line in text.splitlines():
        mm = re.match(r"^\[  FAILED  \] ([A-Za-z_][A-Za-z0-9_/]*\.[A-Za-z0-9_/]+)", line)
        if mm and mm.group(1) not in cases:
            cases.append(mm.group(1))
    return failed, cases


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", metavar="NAME")
    ap.add_argument("--all-unit", action="store_true")
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--list", action="store_true")
    args = ap.parse_args()

    here = os.path.dirname(os.path.abspath(__file__))
    root = os.path.dirname(here)
    mutations = MUTATIONS
    if args.only:
        unknown = set(args.only) - {m.name for m in MUTATIONS}
        if unknown:
            die("unknown mutation(s): " + " ".join(sorted(unknown)))
        mutations = [m for m in MUTATIONS if m.name in args.only]
    if args.list:
        for m in MUTATIONS:
            print(f"{m.name:22} {m.path}: {m.what}")
        return 0
    check_list(root, MUTATIONS)
    if args.check:
        print(f"mutate: {len(MUTATIONS)} mutations, each original found exactly once")
        return 0

    jobs = int(os.environ.get("JOBS", "2"))
    work = os.path.join(root, "build", "mutate")
    scratch = os.path.join(work, "tree")
    os.makedirs(scratch, exist_ok=True)
    log = os.path.join(work, "mutate.log")
    open(log, "w").close()
    status_before = subprocess.run(["git", "-C", root, "status", "--porcelain"], check=True,
                                   capture_output=True, text=True).stdout
    files = tracked_files(root)
    sync_tree(root, scratch, files)
    if not os.path.exists(os.path.join(scratch, "build/host/build.ninja")):
        if run(["nice", "-n", "19", "cmake", "--preset", "host"], scratch, log) != 0:
            die(f"configure failed (see {log})")

    def targets_of(tests):
        return sorted({t.split(".", 1)[1] for t in tests})

    if args.all_unit:
        sel = lambda m: ([], ["unit"], [], SIM_TESTS)
    else:
        sel = lambda m: (targets_of(m.tests), [], m.tests, [])

    # The unmutated copy passes every test the mutations are judged by.
    t0 = time.monotonic()
    all_tests = sorted({t for m in mutations for t in m.tests})
    base_targets = [] if args.all_unit else targets_of(all_tests)
    if build(scratch, base_targets, jobs, log) != 0:
        die(f"the unmutated tree does not build (see {log})")
    if args.all_unit:
        failed, _ = run_tests(scratch, [], ["unit"], jobs, log)
        failed += run_tests(scratch, SIM_TESTS, [], jobs, log)[0]
    else:
        failed, _ = run_tests(scratch, all_tests, [], jobs, log)
    if failed:
        die("the unmutated tree fails " + ", ".join(failed) + f" (see {log})")
    print(f"baseline: {len(all_tests) if not args.all_unit else 'unit label +'} tests pass "
          f"({time.monotonic() - t0:.0f} s)", flush=True)

    rows = []
    for m in mutations:
        path = os.path.join(scratch, m.path)
        original = open(path, encoding="utf-8").read()
        assert original.count(m.original) == 1
        t1 = time.monotonic()
        try:
            with open(path, "w", encoding="utf-8") as f:
                f.write(original.replace(m.original, m.replacement, 1))
            with open(log, "a") as out:
                out.write(f"\n==== mutation {m.name}: {m.path}: {m.original!r} -> "
                          f"{m.replacement!r}\n")
            targets, labels, tests, extra = sel(m)
            if build(scratch, targets, jobs, log) != 0:
                verdict, failed, cases = "DOES NOT COMPILE", [], []
            else:
                if labels:
                    failed, cases = run_tests(scratch, [], labels, jobs, log)
                    f2, c2 = run_tests(scratch, extra, [], jobs, log)
                    failed, cases = failed + f2, cases + c2
                else:
                    failed, cases = run_tests(scratch, tests, [], jobs, log)
                verdict = "KILLED" if failed else "SURVIVED"
        finally:
            with open(path, "w", encoding="utf-8") as f:
                f.write(original)
        secs = time.monotonic() - t1
        rows.append((m, verdict, failed, cases, secs))
        print(f"{m.name:22} {verdict:9} {secs:5.0f} s  {' '.join(failed)}", flush=True)

    # The copy is the working tree again, and the working tree is untouched.
    diff = same_tree(root, scratch, files)
    status_after = subprocess.run(["git", "-C", root, "status", "--porcelain"], check=True,
                                  capture_output=True, text=True).stdout
    total = time.monotonic() - t0
    lines = ["| mutation | file | change | verdict | red tests (first failing cases) | s |",
             "|---|---|---|---|---|---|"]
    for m, verdict, failed, cases, secs in rows:
        shown = ", ".join(cases[:3]) + (f" +{len(cases) - 3}" if len(cases) > 3 else "")
        red = ", ".join(f"`{t}`" for t in failed)
        if shown:
            red += f" ({shown})"
        lines.append(f"| `{m.name}` | `{os.path.basename(m.path)}` | {m.what} | {verdict} | "
                     f"{red} | {secs:.0f} |")
    killed = sum(1 for r in rows if r[1] == "KILLED")
    lines.append("")
    lines.append(f"{killed} of {len(rows)} mutations killed; {total:.0f} s in all (baseline "
                 f"included), -j{jobs}; scratch tree restored: "
                 f"{'yes' if not diff else 'NO: ' + ' '.join(diff)}; working tree unchanged: "
                 f"{'yes' if status_after == status_before else 'NO'}")
    report = "\n".join(lines) + "\n"
    with open(os.path.join(work, "report.md"), "w") as f:
        f.write(report)
    print()
    print(report, end="")
    if diff or status_after != status_before:
        return 2
    return 0 if killed == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
