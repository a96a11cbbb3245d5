"""Tests of the stereo Python package (run by ctest as `python_bindings`).

Skips cleanly when NumPy is missing; the ../shared/data tests skip when that folder is absent.
The figures compared with the CLI come from the same build (STEREO_CLI).
"""
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
import unittest

try:
    import numpy as np
except ImportError:  # pragma: no cover
    np = None

SOURCE_DIR = os.environ.get("STEREO_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "..", ".."))
SAMPLE = os.path.join(SOURCE_DIR, "datasets", "sample", "tsukuba")
SHARED = os.environ.get("STEREO_SHARED_DATA_DIR", os.path.join(SOURCE_DIR, "..", "shared", "data"))
CLI = os.environ.get("STEREO_CLI", "")


def setUpModule():
    if np is None:
        raise unittest.SkipTest("NumPy is not installed (apt-get install python3-numpy)")
    global stereo
    import stereo  # noqa: F401


def read_pair():
    import stereo
    scene = next(stereo.load_dataset(SAMPLE))
    return scene


class MatchTest(unittest.TestCase):
    def test_paths_and_arrays_agree_and_match_the_cli(self):
        left, right = os.path.join(SAMPLE, "imL.png"), os.path.join(SAMPLE, "imR.png")
        d = stereo.match(left, right, spec="sgm", max_disp=16)
        self.assertEqual(d.dtype, np.float32)
        self.assertEqual(d.shape, (288, 384))
        density = float(np.isfinite(d).mean())
        self.assertGreater(density, 0.9)
        scene = read_pair()
        # The scene's canonical float32 images are used without a copy; same result.
        d2 = stereo.match(scene.left, scene.right, spec="sgm", max_disp=16)
        np.testing.assert_array_equal(np.isnan(d), np.isnan(d2))
        np.testing.assert_array_equal(d[np.isfinite(d)], d2[np.isfinite(d2)])
        # uint8 BGR arrays as cv2.imread gives them.
        u8 = np.clip(np.rint(scene.left), 0, 255).astype(np.uint8)
        u8r = np.clip(np.rint(scene.right), 0, 255).astype(np.uint8)
        d3 = stereo.match(u8, u8r, spec="sgm", max_disp=16)
        np.testing.assert_array_equal(np.nan_to_num(d, nan=-1), np.nan_to_num(d3, nan=-1))
        if CLI:
            with tempfile.TemporaryDirectory() as tmp:
                out = os.path.join(tmp, "d.pfm")
                subprocess.run([CLI, "match", left, right, "-p", "sgm", "--max-disp", "16", "-o", out,
                                "--quiet"], check=True)
                cli = stereo.read_disparity(out)
            np.testing.assert_array_equal(np.nan_to_num(d, nan=-1), np.nan_to_num(cli, nan=-1))

    def test_pipeline_is_reused_and_reports_timings(self):
        scene = read_pair()
        p = stereo.Pipeline("census > sgm(paths=4) > wta")
        self.assertEqual(p.spec, "census > sgm(paths=4) > wta")
        a = p(scene)  # a Scene: its images and range
        self.assertEqual(p.last_range, (scene.min_disp, scene.max_disp))
        b = p(scene.left, scene.right, max_disp=scene.max_disp, threads=1)
        np.testing.assert_array_equal(a, b)
        # census > sgm > wta runs as one fused kernel: one timing entry named after the chain.
        self.assertEqual([t["stage"] for t in p.timings], ["census>sgm>wta"])
        self.assertIn("sgm", repr(p))

    def test_threads_run_side_by_side(self):
        scene = read_pair()
        expected = stereo.match(scene.left, scene.right, max_disp=16)
        results = [None, None]

        def work(i):
            results[i] = stereo.Pipeline("sgm")(scene.left, scene.right, max_disp=16, threads=1)

        threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        for r in results:
            np.testing.assert_array_equal(np.nan_to_num(r, nan=-1), np.nan_to_num(expected, nan=-1))

    def test_the_gil_is_released_while_a_pipeline_runs(self):
        scene = read_pair()
        p = stereo.Pipeline("adcensus")
        window = {}

        def work():
            p(scene.left, scene.right, max_disp=16, threads=1)  # warm-up: buffers, registry
            window["start"] = time.perf_counter()
            p(scene.left, scene.right, max_disp=16, threads=1)
            window["end"] = time.perf_counter()

        ticks = []
        t = threading.Thread(target=work)
        t.start()
        while t.is_alive():
            ticks.append(time.perf_counter())
        t.join()
        inner = sum(t_["wall_ms"] for t_ in p.timings) / 1000.0
        self.assertGreater(inner, 0.01, "the run is too short to tell")
        # Ticks of this thread while the C++ stages ran (a margin for the Python parts at both ends):
        # with the GIL held there would be none.
        lo, hi = window["start"] + 0.25 * inner, window["start"] + 0.75 * inner
        during = sum(1 for x in ticks if lo <= x <= hi)
        self.assertGreater(during, 100, "the main thread did not run while the pipeline ran")

    def test_one_pipeline_shared_by_threads_serialises_its_runs(self):
        scene = read_pair()
        p = stereo.Pipeline("census > sgm(paths=4) > wta")
        expected = p(scene.left, scene.right, max_disp=16)
        results = []
        threads = [threading.Thread(target=lambda: results.append(p(scene.left, scene.right, max_disp=16)))
                   for _ in range(3)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        self.assertEqual(len(results), 3)
        for r in results:
            np.testing.assert_array_equal(r, expected)

    def test_gray_paired_with_colour_is_converted(self):
        scene = read_pair()
        gray = np.ascontiguousarray(scene.left.mean(axis=2, dtype=np.float32))
        p = stereo.Pipeline("census > wta")
        d = p(gray, scene.right, max_disp=16)
        self.assertTrue(p.converted_to_gray)
        self.assertEqual(d.shape, gray.shape)

    def test_non_contiguous_and_4_channel_inputs(self):
        scene = read_pair()
        bgra = np.dstack([scene.left, np.full(scene.left.shape[:2], 255, np.float32)])
        d = stereo.match(bgra, scene.right[:, :, ::-1][:, :, ::-1], spec="census > wta", max_disp=16)
        ref = stereo.match(scene.left, scene.right, spec="census > wta", max_disp=16)
        np.testing.assert_array_equal(np.nan_to_num(d, nan=-1), np.nan_to_num(ref, nan=-1))


class ErrorTest(unittest.TestCase):
    def test_bad_spec_raises_with_the_caret_message(self):
        with self.assertRaises(stereo.InvalidArgument) as caught:
            stereo.Pipeline("census > sgm(paht=8) > wta")
        self.assertIn("unknown option 'paht' for stage 'sgm' (did you mean 'paths'?)", str(caught.exception))
        self.assertIsInstance(caught.exception, ValueError)
        self.assertIsInstance(caught.exception, stereo.Error)

    def test_missing_file_is_an_io_error_and_an_os_error(self):
        with self.assertRaises(stereo.IoError) as caught:
            stereo.match("/nonexistent/left.png", "/nonexistent/right.png")
        self.assertIn("/nonexistent/left.png", str(caught.exception))
        self.assertIsInstance(caught.exception, OSError)

    def test_bad_arrays_and_ranges(self):
        scene = read_pair()
        with self.assertRaisesRegex(stereo.InvalidArgument, "unsupported dtype 'int64'"):
            stereo.match(np.zeros((10, 20), np.int64), np.zeros((10, 20), np.int64))
        with self.assertRaisesRegex(stereo.InvalidArgument, "expected an H x W or H x W x C array"):
            stereo.match(np.zeros(10, np.uint8), np.zeros(10, np.uint8))
        with self.assertRaisesRegex(stereo.InvalidArgument, "is empty"):
            stereo.match(scene.left, scene.right, max_disp=4, min_disp=8)
        with self.assertRaisesRegex(stereo.InvalidArgument, "num_threads"):
            stereo.match(scene.left, scene.right, threads=0)
        with self.assertRaisesRegex(stereo.InvalidArgument, "NaN"):
            bad = scene.left.copy()
            bad[0, 0, 0] = np.nan
            stereo.match(bad, scene.right, max_disp=16)
        with self.assertRaises(stereo.InvalidArgument):
            stereo.match(scene.left, scene.right[:-1], max_disp=16)


class RegistryTest(unittest.TestCase):
    def test_stages_and_presets(self):
        stages = {s["name"]: s for s in stereo.stages()}
        self.assertIn("census", stages)
        self.assertEqual(stages["sgm"]["kind"], "aggregation")
        self.assertIn("paths", [o["name"] for o in stages["sgm"]["options"]])
        presets = stereo.presets()
        self.assertTrue(presets["sgm"].startswith("census > sgm("))
        self.assertIn("adcensus", presets)
        self.assertEqual(stereo.default_preset(), "sgm")


class IoTest(unittest.TestCase):
    def test_pfm_and_kitti_png_round_trip(self):
        d = np.array([[1.5, np.nan, 3.25], [0.5, 255.5, 7.0]], np.float32)
        with tempfile.TemporaryDirectory() as tmp:
            pfm, png = os.path.join(tmp, "d.pfm"), os.path.join(tmp, "d.png")
            stereo.write_disparity(pfm, d)
            back = stereo.read_disparity(pfm)
            np.testing.assert_array_equal(np.isnan(back), np.isnan(d))
            np.testing.assert_array_equal(back[np.isfinite(back)], d[np.isfinite(d)])
            stereo.write_disparity(png, d[:, [0, 2]])
            np.testing.assert_array_equal(stereo.read_disparity(png), d[:, [0, 2]])
            with self.assertRaises(stereo.InvalidArgument):
                stereo.write_disparity(os.path.join(tmp, "d.txt"), d)
            self.assertFalse(os.path.exists(os.path.join(tmp, "d.txt")))


class EvaluateTest(unittest.TestCase):
    def test_hand_computed_kitti_figures(self):
        gt = np.full((4, 10), 10.0, np.float32)
        est = gt.copy()
        est[0, :] = 20.0  # 10 of 40 pixels off by 10 px: D1 = 25 %
        noc = np.ones((4, 10), np.uint8)
        noc[0, :5] = 0     # 5 of the bad ones are occluded: D1_noc = 5 / 35
        m = stereo.evaluate(est, gt, kind="kitti", nonoccluded=noc)
        self.assertAlmostEqual(m["D1_all"], 25.0, places=4)
        self.assertAlmostEqual(m["D1_noc"], 100.0 * 5 / 35, places=4)
        self.assertAlmostEqual(m["EPE"], 2.5, places=4)
        m = stereo.evaluate(est, gt, kind="middlebury", max_disp=64)
        self.assertNotIn("bad2.0_noc", m)
        self.assertAlmostEqual(m["bad2.0_all"], 25.0, places=4)
        # Middlebury clips estimates to [0, max_disp]; unset, max_disp is the largest GT + 1 = 11.
        m = stereo.evaluate(est, gt, kind="middlebury")
        self.assertAlmostEqual(m["bad2.0_all"], 0.0, places=4)
        self.assertAlmostEqual(m["avgerr"], 0.25, places=4)
        with self.assertRaisesRegex(stereo.InvalidArgument, "unknown kind 'kiti'"):
            stereo.evaluate(est, gt, kind="kiti")
        with self.assertRaisesRegex(stereo.InvalidArgument, "ground truth is 9x4"):
            stereo.evaluate(est, gt[:, :9], kind="kitti")

    @unittest.skipUnless(CLI, "STEREO_CLI not set")
    def test_scene_figures_equal_stereo_eval(self):
        scene = read_pair()
        d = stereo.Pipeline("sgm")(scene)
        ours = stereo.evaluate(d, scene)
        out = subprocess.run([CLI, "eval", "--data", SAMPLE, "-p", "sgm", "--json"], check=True,
                             capture_output=True, text=True).stdout
        theirs = json.loads(out)["results"][0]["metrics"]
        self.assertEqual(sorted(ours), sorted(theirs))
        self.assertIn("bad2.0_noc", ours)
        for key, value in ours.items():
            self.assertAlmostEqual(value, float(theirs[key]), places=4, msg=key)


class DatasetTest(unittest.TestCase):
    def test_sample_scene(self):
        scenes = list(stereo.load_dataset(SAMPLE))
        self.assertEqual(len(scenes), 1)
        s = scenes[0]
        self.assertEqual(s.dataset, "middlebury2001")
        self.assertEqual(s.left.shape, (288, 384, 3))
        self.assertEqual(s.ground_truth.dtype, np.float32)
        self.assertEqual(s.nonoccluded.dtype, np.uint8)
        self.assertEqual((s.min_disp, s.max_disp), (0, 16))

    def test_missing_root_raises_at_the_call(self):
        with self.assertRaises(stereo.InvalidArgument):
            stereo.load_dataset("/nonexistent/data")

    @unittest.skipUnless(os.path.isdir(SHARED), "../shared/data is absent")
    def test_shared_data_scenes_are_listed(self):
        refs = stereo.discover(SHARED)
        self.assertEqual(len(refs), 36)
        self.assertTrue(any(r.dataset == "kitti2015" for r in refs))


class ExampleTest(unittest.TestCase):
    """The example in examples/ runs on the bundled scene (no display needed)."""

    def test_compare_pipelines_example(self):
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            self.skipTest("matplotlib is not installed (apt-get install python3-matplotlib)")
        script = os.path.join(SOURCE_DIR, "examples", "compare_pipelines.py")
        with tempfile.TemporaryDirectory() as tmp:
            out = os.path.join(tmp, "cmp.png")
            env = dict(os.environ, MPLBACKEND="Agg")
            run = subprocess.run([sys.executable,
                                  script, SAMPLE, "-o", out], env=env, capture_output=True, text=True)
            self.assertEqual(run.returncode, 0, run.stderr)
            self.assertGreater(os.path.getsize(out), 10000)
            self.assertIn("sgm", run.stdout)


if __name__ == "__main__":
    unittest.main()
