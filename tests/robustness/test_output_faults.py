#!/usr/bin/python3
"""Output faults for cloudbake and cloudrender.

Faults: a missing folder, an output path that is a folder, a read-only folder, a full
disk (RLIMIT_FSIZE = `ulimit -f`, and a 64 KiB tmpfs filled to the brim), the output path
equal to an input (same path, another spelling, a hard link, a scene's template).
Each: exit 5, the folder holds exactly what it held before (no partial file, no temporary
file), and an existing file at the target keeps its bytes (SHA-256 before and after).

We run as root, who ignores permission bits, so a read-only folder is made as: a
read-only tmpfs (mount, then remount ro), else `chattr +i`, else the command runs as
`nobody` via setpriv on a 0555 folder. The case is skipped, saying why, only if none works.
"""
import os
import resource
import shutil
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import robust  # noqa: E402

OLD = b"previous complete output: must survive every failed write\n" * 8


def try_cmd(cmd):
    return subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode == 0


class Folder:
    """A folder under a fault, with `prefill` files written before the fault is applied."""

    def __init__(self, path, prefill):
        self.path = path
        self.prefill = prefill
        self.method = None
        self.wrap = []          # command prefix (setpriv)
        self.undo = []
        os.makedirs(path, exist_ok=True)

    def fill(self):
        for name, data in self.prefill.items():
            with open(os.path.join(self.path, name), "wb") as f:
                f.write(data)

    def hashes(self):
        out = {}
        for n in robust.listing(self.path):
            p = os.path.join(self.path, n)
            out[n] = robust.sha256(p) if os.path.isfile(p) else "<dir>"
        return out

    def readonly(self):
        if try_cmd(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", self.path]):
            self.fill()
            if try_cmd(["mount", "-o", "remount,ro", self.path]):
                self.method = "read-only tmpfs"
                self.undo.append(["umount", self.path])
                return True
            try_cmd(["umount", self.path])
        self.fill()
        if try_cmd(["chattr", "+i", self.path]):
            self.method = "chattr +i"
            self.undo.append(["chattr", "-i", self.path])
            return True
        if shutil.which("setpriv"):
            os.chmod(self.path, 0o555)
            self.wrap = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", "--"]
            if try_cmd(self.wrap + ["/bin/true"]):
                self.method = "setpriv nobody + chmod 555"
                return True
            self.wrap = []
        return False

    def tiny_tmpfs(self, free_bytes=4096):
        if not try_cmd(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", self.path]):
            return False
        self.undo.append(["umount", self.path])
        self.fill()
        # Fill the rest, leaving about `free_bytes`.
        st = os.statvfs(self.path)
        avail = st.f_bavail * st.f_frsize
        with open(os.path.join(self.path, ".filler"), "wb") as f:
            f.write(b"\0" * max(0, avail - free_bytes))
        self.method = "64 KiB tmpfs, %d bytes free" % (os.statvfs(self.path).f_bavail * os.statvfs(self.path).f_frsize)
        return True

    def close(self):
        for cmd in reversed(self.undo):
            try_cmd(cmd)
        self.undo = []


class OutputFaults(robust.RobustCase):
    title = "output faults"
    scratch_prefix = "robust-output-"

    def test_faults_leave_the_folder_as_it_was(self):
        args, scratch = self.args, self.scratch
        timeout = 180 if args.sanitized else 60
        folders = []
        if not args.cloudbake and not args.cloudrender:
            self.skipTest("neither executable is built")

        def run_fault(name, program, argv_for, folder, target, limits=None, codes=(5,), words=()):
            """argv_for(target) -> argv; checks exit, folder contents and the old target's bytes."""
            if not self.wanted(name):
                return
            with self.case(name):
                exe = self.executable(name, program)
                before = folder.hashes() if folder else {}
                r = robust.run((folder.wrap if folder else []) + [exe] + argv_for(target), timeout=timeout,
                               limits=limits)
                problems = robust.check_error(r, codes, program, list(words))
                after = folder.hashes() if folder else {}
                if folder and after != before:
                    added = sorted(set(after) - set(before))
                    changed = sorted(n for n in before if after.get(n) != before[n])
                    problems.append("folder changed: added %s, changed %s" % (added, changed))
                left = sorted(set(after) - set(before))
                note = "[%s] %s" % (folder.method if folder and folder.method else "plain", robust.excerpt(r.err, 100))
                self.add(name, r, problems, files_left=",".join(left) or "none", note=note)

        try:
            ind = scratch.sub("in")
            tpl = scratch.write("in/t.json", robust.small_template(voxel_size=15.0))
            vdb_in = os.path.join(ind, "cloud.vdb")
            if args.cloudbake:
                r = robust.run([args.cloudbake, tpl, "-o", vdb_in, "--quiet"], timeout=timeout)
                if r.rc != 0:
                    self.add("bake the input grid", r, ["cloudbake failed"])
                    vdb_in = None
            else:
                robust.make_fog_vdb(vdb_in, dim=48)
            size_note = os.path.getsize(vdb_in) if vdb_in else 0
            print("input grid %s: %d bytes" % (vdb_in, size_note))

            def bake_argv(extra=()):
                return lambda target: [tpl, "-o", target, "--quiet"] + list(extra)

            def render_argv(extra=()):
                return lambda target: [vdb_in, "-o", target, "--quiet", "--res", "320x240"] + list(extra)

            programs = [("cloudbake", bake_argv, ".vdb"), ("cloudbake", bake_argv, ".nvdb")]
            if vdb_in:
                programs += [("cloudrender", render_argv, ".png"), ("cloudrender", render_argv, ".exr")]

            for program, argv, ext in programs:
                tag = "%s %s" % (program, ext)
                # The premise of the full-disk cases: how big is this output when all goes well?
                exe = robust.program_path(args, program)
                if not exe:
                    self.skip("%s: all faults" % tag, "%s not built" % program)
                    continue
                plain = scratch.sub("plain")
                r = robust.run([exe] + argv()(os.path.join(plain, "out" + ext)), timeout=timeout)
                if r.rc != 0 or not os.path.exists(os.path.join(plain, "out" + ext)):
                    self.add("%s: a normal write (premise)" % tag, r, ["the normal write failed"])
                    continue
                full_size = os.path.getsize(os.path.join(plain, "out" + ext))
                shutil.rmtree(plain)
                fsize = min(4096, full_size // 2)
                free = 4096 if full_size > 3 * 4096 else 0
                # Missing folder, output naming a folder.
                run_fault("%s: missing folder" % tag, program, argv(), None,
                          os.path.join(scratch.path, "no", "such", "folder", "out" + ext), words=["folder"])
                f = Folder(scratch.sub("isdir_%s_%s" % (program, ext[1:])), {})
                os.makedirs(os.path.join(f.path, "out" + ext), exist_ok=True)
                run_fault("%s: output path is a folder" % tag, program, argv(), f, os.path.join(f.path, "out" + ext))

                # Read-only folder with an existing target.
                f = Folder(os.path.join(scratch.path, "ro_%s_%s" % (program, ext[1:])), {"out" + ext: OLD})
                folders.append(f)
                if f.readonly():
                    run_fault("%s: read-only folder" % tag, program, argv(), f, os.path.join(f.path, "out" + ext))
                else:
                    self.skip("%s: read-only folder" % tag, "no read-only tmpfs, chattr +i or setpriv available")
                f.close()

                # Full disk via RLIMIT_FSIZE (SIGXFSZ must be ignored so write() fails with EFBIG).
                f = Folder(scratch.sub("fsize_%s_%s" % (program, ext[1:])), {"out" + ext: OLD})
                f.fill()
                f.method = "RLIMIT_FSIZE %d B, output %d B" % (fsize, full_size)
                run_fault("%s: ulimit -f (RLIMIT_FSIZE)" % tag, program, argv(), f, os.path.join(f.path, "out" + ext),
                          limits={resource.RLIMIT_FSIZE: fsize},
                          words=["write failed"] if (program, ext) == ("cloudbake", ".vdb") else ())

                # Full disk via a tiny tmpfs.
                f = Folder(os.path.join(scratch.path, "full_%s_%s" % (program, ext[1:])), {"out" + ext: OLD})
                folders.append(f)
                if f.tiny_tmpfs(free_bytes=free):
                    f.method += ", output %d B" % full_size
                    run_fault("%s: full 64 KiB tmpfs" % tag, program, argv(), f, os.path.join(f.path, "out" + ext))
                else:
                    self.skip("%s: full 64 KiB tmpfs" % tag, "cannot mount tmpfs here")
                f.close()

            # --variations into a full disk: the failing file leaves no partial or temporary file.
            if args.cloudbake:
                f = Folder(os.path.join(scratch.path, "full_variations"), {})
                folders.append(f)
                if f.tiny_tmpfs(free_bytes=40000):
                    name = "cloudbake --variations 4 into a nearly full tmpfs"
                    with self.case(name):
                        before = f.hashes()
                        coarse = scratch.write("in/coarse.json", robust.small_template(voxel_size=70.0))
                        r = robust.run([args.cloudbake, coarse, "-o", os.path.join(f.path, "v.vdb"), "--variations", "4",
                                        "--quiet"], timeout=timeout)
                        problems = robust.check_error(r, (5,), "cloudbake")
                        after = f.hashes()
                        added = sorted(set(after) - set(before))
                        bad = [n for n in added if n.startswith(".")]
                        # Complete earlier variations may stay; each must be a whole grid.
                        for n in added:
                            if not n.startswith("."):
                                rr = robust.run(["vdb_print", os.path.join(f.path, n)], timeout=30)
                                if rr.rc != 0:
                                    bad.append(n + " (not a readable grid)")
                        if bad:
                            problems.append("partial or temporary files: %s" % bad)
                        self.add(name, r, problems, files_left=",".join(added) or "none",
                                 note="[%s] kept %s; %s" % (f.method, added, robust.excerpt(r.err, 80)))
                f.close()

            # Output equal to an input: the input survives byte for byte.
            if args.cloudbake:
                f = Folder(scratch.sub("same_bake"), {})
                named_vdb = os.path.join(f.path, "t.vdb")   # a template named .vdb, so the extension is valid
                shutil.copy(tpl, named_vdb)
                os.link(named_vdb, os.path.join(f.path, "hardlink.vdb"))
                for label, target, words in [("same path", named_vdb, ["is the input file"]),
                                             ("another spelling", os.path.join(f.path, "..", "same_bake", ".", "t.vdb"), ["input"]),
                                             ("a hard link to it", os.path.join(f.path, "hardlink.vdb"), ["input"])]:
                    run_fault("cloudbake: output = input (%s)" % label, "cloudbake",
                              lambda target: [named_vdb, "-o", target, "--quiet"], f, target, words=words)
                scene = os.path.join(f.path, "scene.json")
                with open(scene, "w") as sf:
                    sf.write('{"cloudbake": 1, "name": "s", "clouds": [{"template": "t.vdb"}]}\n')
                run_fault("cloudbake: output = the scene's template", "cloudbake",
                          lambda target: [scene, "-o", target, "--quiet"], f, named_vdb, words=["input"])
            if args.cloudrender and vdb_in:
                f = Folder(scratch.sub("same_render"), {})
                as_png = os.path.join(f.path, "cloud.png")   # a VDB named .png
                shutil.copy(vdb_in, as_png)
                os.link(as_png, os.path.join(f.path, "hardlink.png"))
                for label, target in [("same path", as_png),
                                      ("a hard link to it", os.path.join(f.path, "hardlink.png"))]:
                    run_fault("cloudrender: output = input (%s)" % label, "cloudrender",
                              lambda target: [as_png, "-o", target, "--quiet", "--res", "64x48"], f, target,
                              words=["input"])
                # POV-Ray export: a missing folder and a full disk leave neither .pov nor .df3.
                run_fault("cloudrender --export-pov: missing folder", "cloudrender",
                          lambda target: [vdb_in, "--export-pov", target, "--res", "64x48"], None,
                          os.path.join(scratch.path, "no", "folder", "scene.pov"))
                fp = Folder(os.path.join(scratch.path, "full_pov"), {"scene.pov": OLD})
                folders.append(fp)
                if fp.tiny_tmpfs():
                    run_fault("cloudrender --export-pov: full 64 KiB tmpfs", "cloudrender",
                              lambda target: [vdb_in, "--export-pov", target, "--res", "64x48"], fp,
                              os.path.join(fp.path, "scene.pov"))
                fp.close()
        finally:
            for f in folders:
                f.close()


if __name__ == "__main__":
    robust.main()
