"""ctest python_example: python/examples/repair_kinect.py run as a user runs it.

It must repair the sample Kinect recording, write a PNG that shows the labels (the label
colours are in the picture) and a BVH the module reads back, find the injected faults
(--faults: the repaired error below the input's), and fail with the file's name on bad input.
"""
import os
import re
import subprocess
import sys
import tempfile
import unittest

import numpy as np

import posegraft as pg

DATA = os.environ["POSEGRAFT_SAMPLE_DATA_DIR"]
SCRIPT = os.path.join(os.environ["POSEGRAFT_PYTHON_EXAMPLES"], "repair_kinect.py")
KINECT = os.path.join(DATA, "kinect", "Ges01_wavehand.csv")
SUMMARY = re.compile(r"repair_kinect: Ges01_wavehand\.csv: 154 frames, 25 joints; joint-frames confident (\d+), "
                     r"low (\d+), missing (\d+); replaced (\d+); mean error input ([0-9.]+) mm, repaired ([0-9.]+) mm; ")


def run(*args):
    return subprocess.run([sys.executable, SCRIPT, "--database", os.path.join(DATA, "cmu"), *args],
                          capture_output=True, text=True)


class RepairKinectExample(unittest.TestCase):
    def test_plot_of_a_repair_with_faults(self):
        import matplotlib.image

        with tempfile.TemporaryDirectory() as work:
            png, bvh, cache = (os.path.join(work, n) for n in ("plot.png", "out.bvh", "db.pgdb"))
            done = run("--input", KINECT, "--faults", "--png", png, "--bvh", bvh, "--cache", cache)
            self.assertEqual(done.returncode, 0, done.stderr)
            m = SUMMARY.search(done.stdout)
            self.assertIsNotNone(m, done.stdout)
            confident, low, missing, replaced = (int(x) for x in m.groups()[:4])
            error_input, error_repaired = float(m.group(5)), float(m.group(6))
            self.assertEqual(confident + low + missing, 154 * 25)
            self.assertGreaterEqual(missing, 5 * 21)  # the lost arm: 5 joints x 0.7 s at 30 Hz
            self.assertGreater(replaced, missing)
            self.assertLess(error_repaired, 0.5 * error_input)

            with open(png, "rb") as f:
                self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")
            image = matplotlib.image.imread(png)[:, :, :3]
            self.assertGreater(min(image.shape[:2]), 500)
            for colour in ("#3465a4", "#cc0000", "#edd400"):  # confident, low, missing
                rgb = np.array([int(colour[i:i + 2], 16) / 255 for i in (1, 3, 5)])
                self.assertGreater(np.count_nonzero(np.abs(image - rgb).max(axis=2) < 0.02), 200, colour)

            out = pg.read_bvh(bvh)
            self.assertEqual((len(out), out.skeleton.joint_count), (154, 25))

            # the second run loads the cache written by the first
            self.assertTrue(os.path.getsize(cache) > 0)
            again = run("--input", KINECT, "--png", png, "--cache", cache)
            self.assertEqual(again.returncode, 0, again.stderr)
            self.assertIsNotNone(SUMMARY.search(again.stdout), again.stdout)

    def test_bad_input_names_the_file(self):
        with tempfile.TemporaryDirectory() as work:
            missing = os.path.join(work, "none.csv")
            done = run("--input", missing, "--png", os.path.join(work, "plot.png"))
            self.assertNotEqual(done.returncode, 0)
            self.assertIn("repair_kinect: " + missing, done.stderr)
            self.assertFalse(os.path.exists(os.path.join(work, "plot.png")))


if __name__ == "__main__":
    unittest.main()
