#!/usr/bin/python3
"""Every relative link and image of README.md and docs/*.md resolves.

    test_doc_links.py --root SOURCE_DIR

A link or image `[text](path#anchor)` outside code must name a file or folder that exists
(relative to the page, as GitHub resolves it), and an `#anchor` into a Markdown page must be
one of that page's headings, slugged as GitHub slugs them (lower case, punctuation dropped,
spaces to hyphens, `-1`, `-2` … for repeats). Links with a scheme (https:, mailto:) are not
followed. A failure names the page, the line and the link, and for a missing anchor the
page's anchors that come closest.
"""
import argparse
import difflib
import glob
import os
import re
import sys
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "common"))
import ctest_unittest  # noqa: E402

ARGS = None

FENCE = re.compile(r"^\s*(```|~~~)")
CODE_SPAN = re.compile(r"(`+)(.+?)\1")
# [text](target) and ![alt](target); the text may hold one level of brackets.
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*(<[^>]*>|[^)\s]+)(?:\s+\"[^\"]*\")?\s*\)")
HTML_REF = re.compile(r"<(?:img|a)\s[^>]*?(?:src|href)=\"([^\"]+)\"", re.I)
HTML_ID = re.compile(r"<a\s[^>]*?(?:id|name)=\"([^\"]+)\"", re.I)
HEADING = re.compile(r"^ {0,3}(#{1,6})\s+(.*?)\s*#*\s*$")


def prose_lines(path):
    """(line number, text) of the lines outside fenced code blocks."""
    fence = None
    with open(path, encoding="utf-8") as f:
        for n, line in enumerate(f, 1):
            m = FENCE.match(line)
            if m:
                if fence is None:
                    fence = m.group(1)
                elif m.group(1) == fence:
                    fence = None
                continue
            if fence is None:
                yield n, line.rstrip("\n")


def slug(text):
    """GitHub's anchor of a heading's text."""
    text = CODE_SPAN.sub(lambda m: m.group(2), text)           # `code` keeps its text
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", text)     # links keep their text
    text = re.sub(r"<[^>]+>", "", text)                        # inline HTML goes
    text = re.sub(r"[*_]{1,3}(\S(?:.*?\S)?)[*_]{1,3}", r"\1", text)  # emphasis marks go
    text = text.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path):
    """Every anchor a page offers: its headings' slugs (repeats numbered) and explicit ids."""
    seen = {}
    out = set()
    for _, line in prose_lines(path):
        m = HEADING.match(line)
        if m:
            s = slug(m.group(2))
            k = seen.get(s, 0)
            seen[s] = k + 1
            out.add(s if k == 0 else "%s-%d" % (s, k))
        out.update(HTML_ID.findall(line))
    return out


def links(path):
    """(line number, target) of every link and image outside code."""
    for n, line in prose_lines(path):
        line = CODE_SPAN.sub("", line)
        for m in LINK.finditer(line):
            yield n, m.group(1).strip("<>")
        for t in HTML_REF.findall(line):
            yield n, t


def pages(root):
    return [os.path.join(root, "README.md")] + sorted(glob.glob(os.path.join(root, "docs", "*.md")))


class DocLinks(unittest.TestCase):
    def test_links_resolve(self):
        root = os.path.abspath(ARGS.root)
        cache = {}
        checked = 0
        for page in pages(root):
            rel_page = os.path.relpath(page, root)
            for n, target in links(page):
                if re.match(r"^[a-zA-Z][a-zA-Z0-9+.-]*:", target):
                    continue                                   # https:, mailto:, …
                path, _, anchor = target.partition("#")
                dest = os.path.normpath(os.path.join(os.path.dirname(page), path)) if path else page
                where = "%s:%d: (%s)" % (rel_page, n, target)
                checked += 1
                with self.subTest(link=where):
                    self.assertTrue(os.path.exists(dest), "%s: %s does not exist" % (where, os.path.relpath(dest, root)))
                    if anchor and dest.endswith(".md"):
                        if dest not in cache:
                            cache[dest] = anchors(dest)
                        near = difflib.get_close_matches(anchor, sorted(cache[dest]), n=3)
                        self.assertTrue(anchor in cache[dest], "%s: no heading #%s in %s; nearest: %s"
                                      % (where, anchor, os.path.relpath(dest, root), ", ".join(near) or "none"))
        self.assertGreater(checked, 0, "no links found: is --root the source folder?")

    def test_slug(self):
        # The slugs GitHub gives these headings (checked against github.com's rendering).
        self.assertEqual(slug("What a file resolves to: `--print-input`, `--print-scene`"),
                         "what-a-file-resolves-to---print-input---print-scene")
        self.assertEqual(slug("The renderer's keys"), "the-renderers-keys")
        self.assertEqual(slug("Projected: the 100 km × 100 km sky"), "projected-the-100-km--100-km-sky")
        self.assertEqual(slug("Exporting to POV-Ray"), "exporting-to-pov-ray")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", required=True, help="the source folder (holds README.md and docs/)")
    ARGS, rest = ap.parse_known_args()
    sys.exit(ctest_unittest.main(rest))
