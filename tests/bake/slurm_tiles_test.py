#!/usr/bin/python3
"""A tiled bake on a real single-host Slurm cluster, started and stopped by the test.

usage: slurm_tiles_test.py --cloudbake EXE --cloudrender EXE --examples DIR --slurm-local SCRIPT [SlurmTiles.test_NAME ...]

scripts/slurm-local.sh starts munged, slurmctld and slurmd in a folder of the test's own
(its own munge key, slurm.conf and ports, so a user's cluster is left alone), and waits
until the node is idle. `cloudbake plan` writes the array script, `sbatch --wait` runs it,
`cloudbake merge` joins the tiles, and the result must be the single bake's bytes;
cloudrender renders the tiles as they are, without merging, into the same image as the
merged grid. Faults: a cancelled array and a task that fails leave no tile file, and the
script `plan --missing` writes bakes only the missing tiles, which completes the set. The
cluster is stopped when the test ends, also when it fails or is killed (SIGTERM from
CTest's timeout). Skipped (77) without root or without slurm-wlm and munge.
"""
import filecmp
import glob
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "common"))
import ctest_unittest  # noqa: E402

ARGS = None
CLUSTER = {}  # env of the running cluster, set by start_cluster()


def cluster_env():
    return {**os.environ, "CLOUDBAKE_SLURM_DIR": f"/run/cloudbake-slurm-test-{os.getpid()}",
            "CLOUDBAKE_SLURM_PORT": str(16817 + os.getpid() % 1000 * 2)}


def start_cluster():
    env = cluster_env()
    p = subprocess.run([ARGS.slurm_local, "start"], env=env, capture_output=True, text=True, timeout=180)
    CLUSTER.update(env)
    if p.returncode != 0:
        raise RuntimeError("slurm-local.sh start failed: " + p.stderr + p.stdout)
    CLUSTER["SLURM_CONF"] = os.path.join(env["CLOUDBAKE_SLURM_DIR"], "slurm.conf")


def stop_cluster():
    if CLUSTER:
        subprocess.run([ARGS.slurm_local, "stop"], env=CLUSTER, capture_output=True, text=True, timeout=120)
        CLUSTER.clear()


def slurm(*args, timeout=600, check=True):
    p = subprocess.run(list(map(str, args)), env=CLUSTER, capture_output=True, text=True, timeout=timeout)
    if check and p.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, args))}: exit {p.returncode}: {p.stderr}{p.stdout}")
    return p


def cloudbake(*args):
    p = subprocess.run([ARGS.cloudbake, *map(str, args)], capture_output=True, text=True, timeout=600)
    return p.returncode, p.stdout, p.stderr


def queue_of(job):
    return slurm("squeue", "-h", "-j", job, "-o", "%i %T", check=False).stdout.split("\n")


class SlurmTiles(unittest.TestCase):
    def setUp(self):
        self._tmp = tempfile.TemporaryDirectory(dir="/tmp")
        self.tmp = self._tmp.name

    def tearDown(self):
        self._tmp.cleanup()

    def path(self, name):
        return os.path.join(self.tmp, name)

    def plan(self, src, n, *flags):
        rc, out, err = cloudbake("plan", src, "--tiles", n, "-o", self.path("sky.vdb"), "--sbatch", self.path("sky.sbatch"),
                                 "--cpus-per-task", "1", *flags)
        self.assertEqual(rc, 0, err)
        return out

    def tiles(self):
        return sorted(f for f in glob.glob(self.path("sky_tile_*.vdb")) if os.path.isfile(f))

    def single(self, src, *flags):
        rc, _, err = cloudbake(src, "-o", self.path("whole.vdb"), "-q", *flags)
        self.assertEqual(rc, 0, err)
        return self.path("whole.vdb")

    def merge(self):
        return cloudbake("merge", *self.tiles(), "-o", self.path("sky.vdb"), "-q")

    def test_array_job_merges_to_single_bake(self):
        """sbatch --wait of the plan's array (2 and 4 tiles, throttle 2), merge: the single bake's bytes;
        cloudrender renders the tiles unmerged into the merged grid's image."""
        src = os.path.join(ARGS.examples, "field_humilis.json")
        whole = self.single(src)
        for n in (2, 4):
            with self.subTest(tiles=n):
                for f in glob.glob(self.path("sky*")):
                    os.remove(f)
                self.plan(src, n, "--throttle", "2")
                p = slurm("sbatch", "--wait", self.path("sky.sbatch"))
                self.assertRegex(p.stdout, r"Submitted batch job \d+")
                self.assertEqual(len(self.tiles()), n, os.listdir(self.tmp))
                for log in glob.glob(self.path("sky_tile_*.log")):
                    with open(log) as f:
                        self.assertRegex(f.read(), r"cloudbake: wrote .*sky_tile_\d{4}\.vdb \(tile \d/%d" % n)
                rc, _, err = self.merge()
                self.assertEqual(rc, 0, err)
                self.assertTrue(filecmp.cmp(whole, self.path("sky.vdb"), shallow=False))
                # The tiles rendered directly, as one grid: the same pixels as the merged file.
                images = []
                for inputs, name in ((self.tiles(), "tiles.png"), ([self.path("sky.vdb")], "merged.png")):
                    r = subprocess.run([ARGS.cloudrender, *inputs, "--scene", src, "--res", "160x100", "-o", self.path(name), "-q"],
                                       capture_output=True, text=True, timeout=300)
                    self.assertEqual(r.returncode, 0, r.stderr)
                    images.append(self.path(name))
                self.assertTrue(filecmp.cmp(*images, shallow=False), "the tiles render differently from the merged grid")

    def test_cancelled_and_failed_tasks_then_missing_only(self):
        """scancel during the array, and a task that fails: no tile file, no temporary file; the
        plan's --missing script bakes only those tiles and completes the set."""
        src = os.path.join(ARGS.examples, "cumulus_congestus.json")
        flags = ("--voxel-size", "3")
        self.plan(src, 2, *flags)
        job = slurm("sbatch", "--parsable", self.path("sky.sbatch")).stdout.strip().split(";")[0]
        # Cancel once a task runs (it takes seconds at 3 m), then wait for the queue to empty.
        deadline = time.time() + 120
        while time.time() < deadline and not any(" RUNNING" in line for line in queue_of(job)):
            time.sleep(0.1)
        time.sleep(0.5)
        slurm("scancel", job)
        deadline = time.time() + 120
        while time.time() < deadline and any(line.strip() for line in queue_of(job)):
            time.sleep(0.2)
        self.assertFalse(any(line.strip() for line in queue_of(job)), "the cancelled job did not leave the queue")
        left = [f for f in os.listdir(self.tmp) if not f.endswith((".log", ".sbatch"))]
        self.assertEqual([f for f in left if not f.startswith("sky_tile_")], [], "a cancelled task left a temporary file")
        self.assertLess(len(self.tiles()), 2, "the job was cancelled after both tiles were written; nothing was tested")
        rc, _, err = self.merge() if self.tiles() else cloudbake("merge", "-o", self.path("sky.vdb"))
        self.assertEqual(rc, 2, err)

        # A task that fails: tile 2's output is a folder.
        for f in self.tiles():
            os.remove(f)
        os.mkdir(self.path("sky_tile_0002.vdb"))
        p = slurm("sbatch", "--wait", self.path("sky.sbatch"), check=False)
        self.assertNotEqual(p.returncode, 0, "the array succeeded with a task that cannot write")
        self.assertEqual(self.tiles(), [self.path("sky_tile_0001.vdb")])
        os.rmdir(self.path("sky_tile_0002.vdb"))
        rc, _, err = self.merge()
        self.assertEqual(rc, 2, err)
        self.assertRegex(err, r"missing tile 2/2; .*--array=2 ")

        # Only the missing tile: --missing writes array 2, which completes the set.
        self.plan(src, 2, *flags, "--missing")
        with open(self.path("sky.sbatch")) as f:
            self.assertIn("#SBATCH --array=2\n", f.read())
        before = os.stat(self.path("sky_tile_0001.vdb")).st_mtime_ns
        slurm("sbatch", "--wait", self.path("sky.sbatch"))
        self.assertEqual(os.stat(self.path("sky_tile_0001.vdb")).st_mtime_ns, before, "tile 1 was baked again")
        rc, _, err = self.merge()
        self.assertEqual(rc, 0, err)
        self.assertTrue(filecmp.cmp(self.single(src, *flags), self.path("sky.vdb"), shallow=False))


def main():
    global ARGS
    ARGS = ctest_unittest.parse(["cloudbake", "cloudrender", "examples", "slurm-local"])
    if os.geteuid() != 0:
        print("skipped: the local Slurm cluster needs root")
        return ctest_unittest.SKIP
    missing = [t for t in ("munged", "slurmctld", "slurmd", "sbatch") if not shutil.which(t)]
    if missing:
        print("skipped: not installed: " + ", ".join(missing) + " (scripts/install-deps.sh installs slurm-wlm and munge)")
        return ctest_unittest.SKIP
    # CTest's timeout sends SIGTERM: stop the cluster then too.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    try:
        start_cluster()
        return ctest_unittest.main(ARGS.tests)
    finally:
        stop_cluster()


if __name__ == "__main__":
    sys.exit(main())
