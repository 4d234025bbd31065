#!/usr/bin/python3
"""Interruption leaves neither a partial output nor a temporary file.

For a bake (a template at a small voxel size, a few seconds of work) and a render (a
large --res), each with an existing previous output at the target:
  - SIGINT and SIGTERM during the work (at 30 % of a measured uninterrupted run) and
    during the write (as soon as a temporary file in the target's folder has bytes):
    exit 130 / 143, no temporary file, and the target holds the previous output with its
    old bytes (or, when the signal lands between the final rename and exit, the complete
    new output: its hash equals the uninterrupted run's);
  - SIGINT and SIGTERM during the work with no previous output: exit 130 / 143, and the
    folder stays empty (no target, no temporary file);
  - SIGKILL during the write, at several delays after it starts: the target is either
    the previous file (old hash) or the complete new one (the uninterrupted run's hash,
    the output being deterministic), never anything else. A temporary file may remain
    after SIGKILL (nothing can remove it); it is reported, and must not be the target.
The work is scaled up until the uninterrupted run takes at least 1.5 s, so the signal
always lands while the program runs; a run that finished before its signal fails.
"""
import os
import shutil
import signal
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import robust  # noqa: E402

OLD = b"the previous complete output\n" * 100


def temp_files(folder, target_name):
    return [n for n in robust.listing(folder) if n != target_name]


def nonempty_temp_file(folder, target_name):
    """True once a temporary file with at least one byte exists. The program renames or
    removes it at any moment, so a file listed a moment ago may be gone: that is not an
    error here, just not (or no longer) the moment being waited for."""
    for n in temp_files(folder, target_name):
        try:
            if os.path.getsize(os.path.join(folder, n)) > 0:
                return True
        except FileNotFoundError:
            pass
    return False


class Interrupt(robust.RobustCase):
    title = "interruption"
    scratch_prefix = "robust-interrupt-"

    def test_interruption(self):
        args, scratch = self.args, self.scratch
        if not args.cloudbake and not args.cloudrender:
            self.skipTest("neither executable is built")
        jobs = []
        if args.cloudbake:
            def bake_cmd(scale, target):
                tpl = scratch.write("in/t_%g.json" % scale, robust.small_template(voxel_size=8.0 / scale))
                return [args.cloudbake, tpl, "-o", target, "--quiet"]
            jobs.append(("cloudbake", "cloud.vdb", bake_cmd))
        if args.cloudrender:
            grid = os.path.join(scratch.sub("in"), "grid.vdb")
            if args.cloudbake:
                r = robust.run([args.cloudbake, scratch.write("in/g.json", robust.small_template(voxel_size=10.0)),
                                "-o", grid, "--quiet"], timeout=300)
                if r.rc != 0:
                    self.add("bake the render input", r, ["cloudbake failed"])
            if not os.path.exists(grid):
                robust.make_fog_vdb(grid, dim=64)

            def render_cmd(scale, target):
                w, h = int(1200 * scale), int(800 * scale)
                return [args.cloudrender, grid, "-o", target, "--quiet", "--res", "%dx%d" % (w, h)]
            jobs.append(("cloudrender", "image.png", render_cmd))

        for program, target_name, make_cmd in jobs:
            # Scale the work until an uninterrupted run takes >= 1.5 s.
            scale, ref_hash, ref_seconds = 1.0, None, 0.0
            ref_dir = scratch.sub("ref_" + program)
            for _ in range(6):
                target = os.path.join(ref_dir, target_name)
                r = robust.run(make_cmd(scale, target), timeout=600)
                if r.rc != 0:
                    self.add("%s: uninterrupted reference run" % program, r, ["exit %s" % r.describe()])
                    break
                ref_seconds = r.seconds
                if r.seconds >= 1.5:
                    ref_hash = robust.sha256(target)
                    break
                scale *= 1.6 if r.seconds > 0.6 else 2.5
            if ref_hash is None:
                if ref_seconds:
                    self.add("%s: reference run long enough" % program, None,
                              ["could not make a run last 1.5 s (%.2f s)" % ref_seconds])
                continue
            print("%s: reference run %.2f s at scale %.2f" % (program, ref_seconds, scale), flush=True)

            for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
                for moment in ("during the work", "during the write"):
                    name = "%s: %s %s" % (program, sig.name, moment)
                    if not self.wanted(name):
                        continue
                    with self.case(name):
                        folder = scratch.sub("f_%s_%s_%s" % (program, sig.name, moment.split()[-1]))
                        target = os.path.join(folder, target_name)
                        with open(target, "wb") as f:
                            f.write(OLD)
                        old = robust.sha256(target)
                        state = {}

                        def on_start(p, sig=sig, moment=moment, folder=folder):
                            t0 = time.monotonic()
                            deadline = t0 + 10 * ref_seconds + 30
                            while robust.alive(p) and time.monotonic() < deadline:
                                if moment == "during the work":
                                    if time.monotonic() - t0 >= 0.3 * ref_seconds:
                                        break
                                else:
                                    if nonempty_temp_file(folder, target_name):
                                        break
                                time.sleep(0.0005)
                            state["alive"] = robust.alive(p)
                            state["at"] = time.monotonic() - t0
                            if state["alive"]:
                                # os.kill, not Popen.send_signal: that polls first and may reap the
                                # child, which robust.run() then cannot wait for.
                                os.kill(p.pid, sig)
                        # The write lasts milliseconds: a signal sent as the temporary file shows up
                        # can land after the program finished (exit 0, the complete new file). That
                        # misses the moment rather than showing a bug, so try again a few times.
                        for attempt in range(5):
                            with open(target, "wb") as f:
                                f.write(OLD)
                            state.clear()
                            r = robust.run(make_cmd(scale, target), timeout=10 * ref_seconds + 60, on_start=on_start)
                            missed = r.rc == 0 and os.path.exists(target) and robust.sha256(target) == ref_hash
                            if not missed:
                                break
                            state["alive"] = False
                        problems = []
                        if not state.get("alive"):
                            problems.append("the program had finished before the signal (exit %s)" % r.describe())
                        elif r.rc != code:
                            problems.append("exit %s, expected %d" % (r.describe(), code))
                        if robust.sanitizer_report(r.err):
                            problems.append("sanitizer report")
                        left = temp_files(folder, target_name)
                        if left:
                            problems.append("left: %s" % left)
                        # The target holds the previous file, or (a signal landing between the
                        # rename and exit) the complete new one; never anything else.
                        outcome = "previous file"
                        if not os.path.exists(target):
                            problems.append("the previous output was deleted")
                        elif robust.sha256(target) != old:
                            outcome = "complete new file"
                            if robust.sha256(target) != ref_hash:
                                problems.append("the previous output was changed into something incomplete")
                        self.add(name, r, problems, files_left=",".join(left) or "none",
                                  note="signal at %.3f s of %.2f s; target: %s" % (state.get("at", 0), ref_seconds,
                                                                                  outcome))

            # No previous output: SIGINT and SIGTERM during the work leave the folder empty
            # (no target, no temporary file).
            for sig, code in ((signal.SIGINT, 130), (signal.SIGTERM, 143)):
                name = "%s: %s during the work, no previous output" % (program, sig.name)
                if not self.wanted(name):
                    continue
                with self.case(name):
                    folder = scratch.sub("new_%s_%s" % (program, sig.name))
                    target = os.path.join(folder, target_name)
                    state = {}

                    def on_start(p, sig=sig):
                        t0 = time.monotonic()
                        deadline = t0 + 10 * ref_seconds + 30
                        while robust.alive(p) and time.monotonic() < deadline:
                            if time.monotonic() - t0 >= 0.3 * ref_seconds:
                                break
                            time.sleep(0.0005)
                        state["alive"] = robust.alive(p)
                        state["at"] = time.monotonic() - t0
                        if state["alive"]:
                            os.kill(p.pid, sig)  # not send_signal: it may reap the child
                    r = robust.run(make_cmd(scale, target), timeout=10 * ref_seconds + 60, on_start=on_start)
                    problems = []
                    if not state.get("alive"):
                        problems.append("the program had finished before the signal (exit %s)" % r.describe())
                    elif r.rc != code:
                        problems.append("exit %s, expected %d" % (r.describe(), code))
                    if robust.sanitizer_report(r.err):
                        problems.append("sanitizer report")
                    left = robust.listing(folder)
                    if left:
                        problems.append("left: %s" % left)
                    self.add(name, r, problems, files_left=",".join(left) or "none",
                             note="signal at %.3f s of %.2f s" % (state.get("at", 0), ref_seconds))

            # SIGKILL during the write, at several delays after the first written byte.
            for delay in (0.0, 0.002, 0.01, 0.05, 0.2):
                name = "%s: SIGKILL %.3f s into the write" % (program, delay)
                if not self.wanted(name):
                    continue
                with self.case(name):
                    folder = scratch.sub("kill_%s_%g" % (program, delay))
                    target = os.path.join(folder, target_name)
                    with open(target, "wb") as f:
                        f.write(OLD)
                    old = robust.sha256(target)
                    state = {}

                    def on_start(p, delay=delay, folder=folder):
                        deadline = time.monotonic() + 10 * ref_seconds + 30
                        while robust.alive(p) and time.monotonic() < deadline:
                            if nonempty_temp_file(folder, target_name):
                                break
                            time.sleep(0.0005)
                        time.sleep(delay)
                        state["alive"] = robust.alive(p)
                        if state["alive"]:
                            os.kill(p.pid, signal.SIGKILL)  # not send_signal: it may reap the child
                    r = robust.run(make_cmd(scale, target), timeout=10 * ref_seconds + 60, on_start=on_start)
                    problems = []
                    outcome = "absent"
                    if os.path.exists(target):
                        h = robust.sha256(target)
                        outcome = "previous file" if h == old else ("complete new file" if h == ref_hash else "OTHER")
                    if outcome == "OTHER":
                        problems.append("the target is neither the previous nor the complete new file")
                    if outcome == "absent":
                        problems.append("the previous output was deleted")
                    # rc 0: it finished between our check and the kill (a zombie ignores signals);
                    # then the target must be the complete new file.
                    if r.rc == 0:
                        state["alive"] = False
                        if outcome != "complete new file":
                            problems.append("exit 0 but the target is not the complete new file")
                    elif r.rc != -signal.SIGKILL:
                        problems.append("exit %s, expected SIGKILL" % r.describe())
                    left = temp_files(folder, target_name)
                    note = "target: %s; %s" % (outcome, ("stale temp file %s (expected after SIGKILL)" % left) if left
                                               else "no temp file")
                    if not state.get("alive"):
                        note += "; finished before the kill"
                    for n in left:
                        os.unlink(os.path.join(folder, n))
                    self.add(name, r, problems, files_left=",".join(left) or "none", note=note)
            shutil.rmtree(ref_dir, ignore_errors=True)


if __name__ == "__main__":
    robust.main()
