#!/usr/bin/python3
"""Bad weather maps and sections are refused: the exit status of other bad scenes (2; a
missing map 3, as a missing template), a message naming the key as FILE:LINE:COLUMN: /pointer
(and the pixel x, y for a bad sample), and nothing written in the output folder.

    test_weather_input.py --cloudbake B --examples DIR
"""
import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import unittest

import numpy as np
import OpenImageIO as oiio

ARGS = None


def write_exr(path, red):
    h, w = red.shape
    rgb = np.zeros((h, w, 3), np.float32)
    rgb[..., 0] = red
    out = oiio.ImageOutput.create(path)
    out.open(path, oiio.ImageSpec(w, h, 3, oiio.FLOAT))
    out.write_image(rgb)
    out.close()


def write_text(path, text):
    with open(path, "w") as f:
        f.write(text)


class WeatherInput(unittest.TestCase):
    def refused(self, weather, pointer, words, status=2, files=None):
        with tempfile.TemporaryDirectory() as d:
            for name, make in (files or {}).items():
                make(os.path.join(d, name))
            doc = {"cloudbake": 1, "voxel_size": 100,
                   "weather": dict({"area": {"min": [-8000, -8000], "max": [8000, 8000]},
                                    "templates": [os.path.join(ARGS.examples, "cumulus_humilis.json")]}, **weather)}
            scene = os.path.join(d, "sky.json")
            with open(scene, "w") as f:
                json.dump(doc, f, indent=1)
            out = os.path.join(d, "out")
            os.mkdir(out)
            r = subprocess.run([ARGS.cloudbake, scene, "-o", os.path.join(out, "sky.vdb")], capture_output=True, text=True)
            self.assertEqual(r.returncode, status, r.stderr)
            self.assertRegex(r.stderr, r"^cloudbake: .*sky\.json:\d+:\d+: " + re.escape(pointer) + r"(/[^:\s]*)?:")
            for w in words:
                self.assertIn(w, r.stderr)
            self.assertEqual(os.listdir(out), [], "a refused scene left files behind")

    def test_map_not_an_image(self):
        self.refused({"map": "map.png"}, "/weather/map", ["not an image", "PNG, EXR or TIFF"],
                     files={"map.png": lambda p: write_text(p, "this is not a picture\n")})

    def test_map_empty_file(self):
        self.refused({"map": "map.exr"}, "/weather/map", ["empty (0 bytes)"], files={"map.exr": lambda p: write_text(p, "")})

    def test_map_missing(self):
        self.refused({"map": "nowhere.png"}, "/weather/map", ["no such file"], status=3)

    def test_map_nan(self):
        red = np.full((8, 12), 0.3, np.float32)
        red[5, 3] = np.nan
        self.refused({"map": "map.exr"}, "/weather/map", ["pixel x=3, y=5", "NaN", "expected a value in [0, 1]"],
                     files={"map.exr": lambda p: write_exr(p, red)})

    def test_map_out_of_range(self):
        red = np.full((8, 12), 0.3, np.float32)
        red[2, 7] = 1.5
        self.refused({"map": "map.exr"}, "/weather/map", ["pixel x=7, y=2", "1.5", "coverage (red)"],
                     files={"map.exr": lambda p: write_exr(p, red)})

    def test_area_of_zero_size(self):
        self.refused({"coverage": 0.3, "area": {"min": [0, -8000], "max": [0, 8000]}}, "/weather/area/max",
                     ["equal to min", "non-zero size"])

    def test_empty_template_list(self):
        self.refused({"coverage": 0.3, "templates": []}, "/weather/templates", ["empty array", "at least 1"])

    def test_map_and_coverage(self):
        self.refused({"coverage": 0.3, "map": "m.png"}, "/weather/coverage", ["both a map and a coverage"])

    def test_neither_map_nor_coverage(self):
        self.refused({}, "/weather", ["neither"])

    def test_spacing_cannot_hold_the_coverage(self):
        self.refused({"coverage": 0.7, "min_spacing": 6000}, "/weather/min_spacing",
                     ["falls short of the map's", "expected a smaller min_spacing"])


if __name__ == "__main__":
    p = argparse.ArgumentParser()
    p.add_argument("--cloudbake", required=True)
    p.add_argument("--examples", required=True)
    ARGS, rest = p.parse_known_args()
    unittest.main(argv=[sys.argv[0]] + rest, verbosity=2)
