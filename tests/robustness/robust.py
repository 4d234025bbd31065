"""Shared helpers for the robustness tests (bad input, faults, limits).

Every script runs the real executables with bad input or under a fault, checks the exit
status (docs/FORMATS.md: 2 usage/template, 3 input file, 4 limit, 5 output, 130/143 interrupted),
the message and the files left behind. Each script is a unittest TestCase (a
RobustCase); each case is a subTest of it, which prints one table row:

    case | exit | files left | message excerpt | verdict

A case FAILS when any of its checks does not hold; a crash (a signal other than the one
the test sent, or a sanitizer report) or a hang (the per-case timeout) always fails.
robust.main() exits 1 when a case failed, 77 when nothing could run (every test or
every case skipped, e.g. the executable is not built; CTest: skipped), else 0.
"""
import argparse
import contextlib
import hashlib
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

SKIP = 77
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "common"))
import ctest_unittest  # noqa: E402
INPUTS = os.path.join(HERE, "inputs")

EXIT_USAGE, EXIT_INPUT, EXIT_LIMIT, EXIT_OUTPUT = 2, 3, 4, 5


def parse_args(extra=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--cloudbake")
    ap.add_argument("--cloudrender")
    ap.add_argument("--sanitized", type=int, default=0,
                    help="1 in the ASan build: no `ulimit -v` (ASan reserves terabytes of shadow), longer timeouts")
    ap.add_argument("--keep", action="store_true", help="keep the scratch folder")
    ap.add_argument("--only", help="regex: run only the cases whose name matches")
    ap.add_argument("tests", nargs="*", help="TestCase or TestCase.test_name of the script (default: all)")
    if extra:
        extra(ap)
    return ap.parse_args()


ARGS = None  # the parsed command line, set by main()


def main(extra=None):
    """Parse the command line (parse_args) and run the calling script's TestCases."""
    global ARGS
    ARGS = parse_args(extra)
    sys.exit(ctest_unittest.main(ARGS.tests))


class Result:
    def __init__(self, args, cmd, rc, out, err, seconds, maxrss_kib, timed_out):
        self.args, self.cmd, self.rc, self.out, self.err = args, cmd, rc, out, err
        self.seconds, self.maxrss_kib, self.timed_out = seconds, maxrss_kib, timed_out

    def crashed(self, sent=None):
        """A signal we did not send, or a sanitizer report."""
        if self.timed_out:
            return True
        if self.rc < 0 and (sent is None or -self.rc != sent):
            return True
        if self.rc >= 128 and self.rc not in (130, 143):
            return True
        return sanitizer_report(self.err)

    def describe(self):
        if self.timed_out:
            return "HANG (timeout)"
        if self.rc < 0:
            return "signal %s" % signal.Signals(-self.rc).name
        return str(self.rc)


def sanitizer_report(err):
    return bool(re.search(r"ERROR: (AddressSanitizer|LeakSanitizer|UndefinedBehaviorSanitizer)|runtime error:", err))


def program_path(args, program):
    """--cloudbake or --cloudrender, by program name (None when that one is not built)."""
    return args.cloudbake if program == "cloudbake" else args.cloudrender


def run(cmd, timeout=60, limits=None, cwd=None, env=None, on_start=None):
    """Run a command with optional rlimits {RLIMIT_*: value}; returns a Result with this
    child's own peak RSS (os.wait4). `on_start(popen)` runs while the child runs (it may
    send signals); output goes to files, so a chatty child never blocks on a pipe."""
    cmd = [str(c) for c in cmd]

    def preexec():
        # As a user's shell would start it, even when CI runs us with SIGINT ignored.
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        for res, val in (limits or {}).items():
            resource.setrlimit(res, (val, val))
    t0 = time.monotonic()
    with tempfile.TemporaryFile() as fo, tempfile.TemporaryFile() as fe:
        p = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=fo, stderr=fe, preexec_fn=preexec,
                             cwd=cwd, env=env)
        if on_start:
            on_start(p)
        deadline = t0 + timeout
        timed_out = False
        while True:
            pid, status, ru = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() > deadline:
                timed_out = True
                p.kill()
                pid, status, ru = os.wait4(p.pid, 0)
                break
            time.sleep(0.002)
        p.returncode = os.waitstatus_to_exitcode(status)
        fo.seek(0)
        fe.seek(0)
        out, err = fo.read().decode("utf-8", "replace"), fe.read().decode("utf-8", "replace")
    return Result(cmd, cmd, p.returncode, out, err, time.monotonic() - t0, ru.ru_maxrss, timed_out)


def alive(p):
    """True while the child runs; unlike Popen.poll() it does not reap it (run() does)."""
    try:
        return os.waitid(os.P_PID, p.pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is None
    except ChildProcessError:
        return False


def sha256(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def listing(folder):
    """Every entry of a folder, hidden ones included (temporary files start with '.')."""
    try:
        return sorted(os.listdir(folder))
    except FileNotFoundError:
        return []


def excerpt(text, n=110):
    t = " ".join(text.strip().split())
    return t if len(t) <= n else t[: n - 3] + "..."


class RobustCase(unittest.TestCase):
    """A robustness script's TestCase. self.args is the command line, self.scratch a
    scratch folder (removed afterwards unless --keep). Each case runs inside
    `with self.case(name):` -- a subTest -- and ends with self.add(...), which prints the
    table row and fails the subTest with the case's problems, or self.skip(...)."""

    title = "robustness"
    scratch_prefix = "robust-"

    @classmethod
    def setUpClass(cls):
        print("== %s" % cls.title, flush=True)

    def setUp(self):
        print(flush=True)  # end the runner's "test_name ... " line: one table row a line
        self.args = ARGS
        self.only = re.compile(self.args.only) if getattr(self.args, "only", None) else None
        self.rows = []
        self._in_case = False
        self.scratch = Scratch(self.args, self.scratch_prefix)
        self.addCleanup(self.scratch.close)

    def wanted(self, name):
        """False when --only filters the case out."""
        return self.only is None or bool(self.only.search(name))

    def need(self, *programs):
        """Skip the whole test unless the programs are built."""
        missing = [p for p in programs if not program_path(self.args, p)]
        if missing:
            self.skipTest("the %s target is not built" % ", ".join(missing))

    @contextlib.contextmanager
    def case(self, name):
        outer = self._in_case
        self._in_case = True
        try:
            with self.subTest(case=name):
                yield
        finally:
            self._in_case = outer

    def add(self, name, result, problems, files_left="-", note=None):
        """Print the case's row; the case (its subTest) fails when there are problems."""
        if not self._in_case:
            with self.case(name):
                return self.add(name, result, problems, files_left, note)
        verdict = "ok" if not problems else "FAIL: " + "; ".join(problems)
        msg = note if note is not None else (excerpt(result.err) if result is not None else "")
        rc = result.describe() if result is not None else "-"
        row = (name, rc, files_left, msg, verdict)
        self.rows.append(row)
        print("| %s | %s | %s | %s | %s |" % row, flush=True)
        if problems:
            detail = ""
            if result is not None:
                detail = "\n    command: %s\n    stderr: %s" % (" ".join(map(str, result.cmd)), result.err.strip()[-2000:])
            self.fail("%s: %s%s" % (name, "; ".join(problems), detail))
        return True

    def skip(self, name, reason):
        """The case is skipped (its subTest), saying why."""
        if not self._in_case:
            with self.case(name):
                return self.skip(name, reason)
        row = (name, "-", "-", reason, "skipped")
        self.rows.append(row)
        print("| %s | - | - | %s | skipped |" % (name, reason), flush=True)
        self.skipTest(reason)

    def executable(self, name, program):
        """The executable case `name` runs; the case is skipped when it is not built."""
        exe = program_path(self.args, program)
        if not exe:
            self.skip(name, "%s not built" % program)
        return exe


def check_error(result, codes, program, must_contain=(), must_match=(), sent=None):
    """Problems with an expected refusal: exit code, 'program: ' prefix, message content."""
    problems = []
    if result.crashed(sent):
        problems.append("crash/hang: %s" % result.describe())
        return problems
    if isinstance(codes, int):
        codes = (codes,)
    if result.rc not in codes:
        problems.append("exit %s, expected %s" % (result.describe(), " or ".join(map(str, codes))))
    if not result.err.startswith(program + ":"):
        problems.append("stderr does not start with '%s:'" % program)
    for word in must_contain:
        if word.lower() not in result.err.lower():
            problems.append("message lacks %r" % word)
    for rx in must_match:
        if not re.search(rx, result.err):
            problems.append("message does not match /%s/" % rx)
    return problems


class Scratch:
    """A scratch folder, removed at exit unless --keep."""

    def __init__(self, args, prefix):
        self.path = tempfile.mkdtemp(prefix=prefix)
        os.chmod(self.path, 0o755)
        self.keep = args.keep
        self.closed = False

    def sub(self, name):
        p = os.path.join(self.path, name)
        os.makedirs(p, exist_ok=True)
        return p

    def write(self, name, data):
        p = os.path.join(self.path, name)
        os.makedirs(os.path.dirname(p), exist_ok=True)
        with open(p, "wb" if isinstance(data, bytes) else "w") as f:
            f.write(data)
        return p

    def close(self):
        if self.closed:
            return
        self.closed = True
        if self.keep:
            print("scratch kept: %s" % self.path)
        else:
            shutil.rmtree(self.path, ignore_errors=True)


def small_template(voxel_size=20.0, name="robust small", seed=3, extra=None):
    """A small two-ellipsoid cumulus: bakes in well under a second at voxel 20 m."""
    import json
    t = {
        "cloudbake": 1,
        "name": name,
        "voxel_size": voxel_size,
        "density_scale": 1.0,
        "noise": {"seed": seed, "space": "ellipsoid", "scale": 1.0, "octaves": 0},
        "threshold": {"boundary": 0.6, "falloff": 2.0},
        "ellipsoids": [
            {"center": [0, 1200, 0], "radii": [700, 350, 500]},
            {"center": [350, 1400, 100], "radii": [400, 300, 350]},
        ],
    }
    if extra:
        extra(t)
    return json.dumps(t, indent=2) + "\n"


def make_fog_vdb(path, dim=16, value=1.0, name="density", extra_grids=(), half=False):
    """A fog-volume box made with pyopenvdb (not by cloudbake: the renderer must read any tool's grids)."""
    import pyopenvdb as vdb
    g = vdb.FloatGrid()
    g.fill((0, 0, 0), (dim - 1, dim - 1, dim - 1), value, True)
    # A little structure so images and hashes depend on the data.
    acc = g.getAccessor()
    for i in range(dim):
        acc.setValueOn((i, i % dim, (2 * i) % dim), value * 0.25)
    g.name = name
    g.gridClass = vdb.GridClass.FOG_VOLUME
    g.transform = vdb.createLinearTransform(voxelSize=10.0)
    if half:
        g.saveFloatAsHalf = True
    vdb.write(path, grids=[g] + list(extra_grids))
    return path
