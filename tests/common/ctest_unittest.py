"""Run unittest TestCases as one CTest test, with CTest's exit codes.

    sys.exit(ctest_unittest.main(names))

runs the named tests of __main__ (all of them when `names` is empty; a name is
"Class" or "Class.test_method") with a verbose runner on stdout and returns
  0   every test passed (some subtests may have been skipped),
  1   a test or subtest failed or raised,
  77  nothing was checked: every test was skipped, wholly (unittest.SkipTest at its
      top) or in all of its subtests -- CTest reports it as skipped with
      SKIP_RETURN_CODE 77 (e.g. Blender or POV-Ray is not installed).
"""
import collections
import sys
import unittest

SKIP = 77


class _Result(unittest.TextTestResult):
    """Counts, per test, the subtests that passed and those that were skipped."""

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.sub_passed = collections.Counter()
        self.sub_skipped = collections.Counter()
        self.whole_skipped = set()

    def addSubTest(self, test, subtest, err):
        super().addSubTest(test, subtest, err)
        if err is None:
            self.sub_passed[test.id()] += 1

    def addSkip(self, test, reason):
        super().addSkip(test, reason)
        if isinstance(test, unittest.case._SubTest):
            self.sub_skipped[test.test_case.id()] += 1
        else:
            self.whole_skipped.add(test.id())


class _Runner(unittest.TextTestRunner):
    resultclass = _Result

    def __init__(self):
        super().__init__(stream=sys.stdout, verbosity=2)


def exit_code(result, test_ids):
    if not result.wasSuccessful():
        return 1
    if not test_ids:
        return SKIP
    for tid in test_ids:
        if tid in result.whole_skipped:
            continue
        if result.sub_skipped[tid] and not result.sub_passed[tid]:
            continue
        return 0
    return SKIP


def _ids(suite):
    for t in suite:
        if isinstance(t, unittest.TestSuite):
            yield from _ids(t)
        else:
            yield t.id()


def main(names=(), module="__main__"):
    loader = unittest.TestLoader()
    mod = sys.modules[module]
    if names:
        suite = loader.loadTestsFromNames(list(names), mod)
    else:
        suite = loader.loadTestsFromModule(mod)
    ids = list(_ids(suite))
    if not ids:
        print("no tests match %s" % list(names))
        return 1
    result = _Runner().run(suite)
    return exit_code(result, ids)


def parse(required=(), optional=()):
    """A test script's command line: `--NAME PATH` for each name in `required`, and for each
    in `optional` (which may be left out: then ""), then the tests to run (see main()).
    Dashes in a name become underscores in the result, as argparse does."""
    import argparse
    ap = argparse.ArgumentParser()
    for name in required:
        ap.add_argument("--" + name, required=True)
    for name in optional:
        ap.add_argument("--" + name, default="")
    ap.add_argument("tests", nargs="*", help="Class or Class.test_NAME (default: all)")
    return ap.parse_args()
