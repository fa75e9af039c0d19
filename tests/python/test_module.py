"""Tests of the posegraft Python module on the sample data (ctest python_module).

The whole-clip call, the frame-by-frame call and the C++ Pipeline (posegraft-python-reference)
must give the same bits; posegraft-repair the same labels; bad input must raise naming the
problem. Environment (set by tests/python/CMakeLists.txt): PYTHONPATH with the module,
POSEGRAFT_SAMPLE_DATA_DIR, POSEGRAFT_PYTHON_REFERENCE, POSEGRAFT_REPAIR (when built).
"""
import csv
import functools
import os
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import numpy as np

import posegraft as pg

DATA = os.environ["POSEGRAFT_SAMPLE_DATA_DIR"]
CMU = os.path.join(DATA, "cmu")
KINECT = os.path.join(DATA, "kinect", "Ges01_wavehand.csv")
KINECT_OTHER = os.path.join(DATA, "kinect", "Ges03_drawlines.csv")
REFERENCE = os.environ["POSEGRAFT_PYTHON_REFERENCE"]


def bits(a):
    """The array's bytes as unsigned integers: equality of these is bit-identity (NaN included)."""
    a = np.ascontiguousarray(a)
    return a.view(np.uint32) if a.dtype == np.float32 else a


@functools.lru_cache(maxsize=None)
def kinect_setup():
    """The recording and a database at its rate (built once for every test class)."""
    clip = pg.read_kinect2_csv(KINECT)
    return clip, pg.Database.from_folders(CMU, clip.skeleton, frame_rate_hz=clip.frame_rate_hz)


def repair_clip(pipeline, clip):
    return pipeline.repair(clip.rotations, clip.states, times=clip.times,
                           root_translation=clip.root_translation, positions=clip.positions)


def repair_by_frame(pipeline, clip):
    rotations, labels, replaced = [], [], []
    for f in range(len(clip)):
        out = pipeline.process(clip.rotations[f], clip.times[f], clip.states[f], clip.root_translation[f],
                               None if clip.positions is None else clip.positions[f])
        rotations.append(out.rotations)
        labels.append(out.labels)
        replaced.append(out.replaced)
    return np.stack(rotations), np.stack(labels), np.stack(replaced)


def run_reference(workdir, *args):
    prefix = os.path.join(workdir, "reference")
    line = subprocess.run([REFERENCE, "--database", CMU, "--out", prefix, *args], check=True,
                          capture_output=True, text=True).stdout.split()
    frames, joints = int(line[1]), int(line[3])
    rotations = np.fromfile(prefix + ".rotations", dtype=np.float32).reshape(frames, joints, 4)
    labels = np.fromfile(prefix + ".labels", dtype=np.uint8).reshape(frames, joints)
    replaced = np.fromfile(prefix + ".replaced", dtype=np.uint8).reshape(frames, joints).astype(bool)
    return rotations, labels, replaced


class KinectRecording(unittest.TestCase):
    """A real Kinect v2 recording (tracker states and positions), database of the CMU sample clips."""

    @classmethod
    def setUpClass(cls):
        cls.clip, cls.db = kinect_setup()
        cls.model = pg.PipelineModel(cls.db)
        cls.result = repair_clip(pg.Pipeline(cls.model), cls.clip)

    def test_reads_the_recording(self):
        clip = self.clip
        self.assertEqual(clip.skeleton.name, "kinect_v2")
        self.assertEqual(clip.rotations.shape, (len(clip), 25, 4))
        self.assertEqual(clip.rotations.dtype, np.float32)
        self.assertEqual(clip.positions.shape, (len(clip), 25, 3))
        np.testing.assert_allclose(np.linalg.norm(clip.rotations, axis=2), 1.0, atol=1e-5)
        self.assertTrue(np.all(np.diff(clip.times) > 0))
        # the recording has joints the tracker only inferred: the input is not all tracked
        self.assertGreater(np.count_nonzero(clip.states != int(pg.JointState.tracked)), 0)

    def test_whole_clip_equals_frame_by_frame(self):
        rotations, labels, replaced = repair_by_frame(pg.Pipeline(self.model), self.clip)
        np.testing.assert_array_equal(bits(rotations), bits(self.result.rotations))
        np.testing.assert_array_equal(labels, self.result.labels)
        np.testing.assert_array_equal(replaced, self.result.replaced)

    def test_offline_equals_the_cpp_offline_repair(self):
        with tempfile.TemporaryDirectory() as work:
            rotations, labels, _ = run_reference(work, "--input", KINECT, "--kinect", "--offline")
        pipeline = pg.Pipeline(self.model)
        r = pipeline.repair_clip(self.clip, offline=True)
        np.testing.assert_array_equal(bits(rotations), bits(r.rotations))
        np.testing.assert_array_equal(labels, r.labels)
        np.testing.assert_array_equal(r.labels, self.result.labels)  # the live pass's labels
        # both sides changed the repair somewhere, and only where a joint was not trusted
        changed = np.any(bits(r.rotations) != bits(self.result.rotations), axis=2)
        self.assertGreater(np.count_nonzero(changed), 20)
        self.assertFalse(np.any(changed & (r.labels == int(pg.Label.confident)) & ~self.result.replaced))
        # the backward pass left the pipeline reset: the next clip starts fresh
        again = pipeline.repair_clip(self.clip)
        np.testing.assert_array_equal(bits(again.rotations), bits(self.result.rotations))

    def test_repair_clip_takes_the_clip_arrays(self):
        r = pg.Pipeline(self.model).repair_clip(self.clip)
        np.testing.assert_array_equal(bits(r.rotations), bits(self.result.rotations))

    def test_whole_clip_equals_the_cpp_pipeline(self):
        with tempfile.TemporaryDirectory() as work:
            rotations, labels, replaced = run_reference(work, "--input", KINECT, "--kinect")
        # the repair did something on this input, so equality is not the trivial one
        self.assertGreater(np.count_nonzero(labels != int(pg.Label.confident)), 20)
        self.assertGreater(np.count_nonzero(replaced), 20)
        np.testing.assert_array_equal(bits(rotations), bits(self.result.rotations))
        np.testing.assert_array_equal(labels, self.result.labels)
        np.testing.assert_array_equal(replaced, self.result.replaced)

    def test_labels_equal_posegraft_repair(self):
        tool = os.environ.get("POSEGRAFT_REPAIR")
        if not tool:
            self.skipTest("posegraft-repair not built (POSEGRAFT_BUILD_EXAMPLES=OFF)")
        names = self.clip.skeleton.joint_names
        with tempfile.TemporaryDirectory() as work:
            labels_csv = os.path.join(work, "labels.csv")
            subprocess.run([tool, "--database", CMU, "--input", KINECT, "--input-format", "kinect2-csv", "--quiet",
                            "--output", os.path.join(work, "out.bvh"), "--labels", labels_csv], check=True)
            with open(labels_csv, newline="") as f:
                rows = list(csv.DictReader(f))
        self.assertGreater(len(rows), len(self.clip))
        for row in rows:
            expected = pg.LABEL_NAMES[self.result.labels[int(row["frame"]), names.index(row["joint"])]]
            self.assertEqual(row["label"], expected, row)

    def test_inputs_are_read_in_place(self):
        # the clip's arrays are C-contiguous of the right dtypes: nothing is copied
        self.assertEqual(self.result.converted, [])
        rotations = self.clip.rotations[::-1].copy()  # a fresh float32 array: still in place
        r = pg.Pipeline(self.model).repair(rotations, times=self.clip.times)
        self.assertEqual(r.converted, [])

    def test_outputs_are_written_in_place(self):
        r = self.result
        n, j = len(self.clip), self.clip.skeleton.joint_count
        for name, shape, dtype in [("rotations", (n, j, 4), np.float32), ("labels", (n, j), np.uint8),
                                   ("decided_by", (n, j), np.uint8), ("replaced", (n, j), np.bool_),
                                   ("root_translation", (n, 3), np.float32), ("search_complete", (n,), np.bool_)]:
            a = getattr(r, name)
            self.assertEqual((a.shape, a.dtype), (shape, dtype), name)
            # the array the C++ loop wrote, not a copy of a buffer of its own
            self.assertTrue(a.flags.owndata and a.flags.c_contiguous, name)
        out = np.full_like(self.clip.rotations, np.nan)
        pipeline = pg.Pipeline(self.model)
        again = pipeline.repair(self.clip.rotations, self.clip.states, times=self.clip.times,
                                root_translation=self.clip.root_translation, positions=self.clip.positions, out=out)
        self.assertTrue(np.shares_memory(again.rotations, out))
        np.testing.assert_array_equal(bits(out), bits(r.rotations))

    def test_in_place_repair_of_the_input(self):
        rotations = self.clip.rotations.copy()
        r = pg.Pipeline(self.model).repair(rotations, self.clip.states, times=self.clip.times,
                                           root_translation=self.clip.root_translation,
                                           positions=self.clip.positions, out=rotations)
        self.assertTrue(np.shares_memory(r.rotations, rotations))
        np.testing.assert_array_equal(bits(rotations), bits(self.result.rotations))

    def test_converted_inputs_give_the_same_result(self):
        # float64, a strided view and int64 states are converted once; the bits stay the same
        c = self.clip
        wide = np.zeros((len(c), 25, 8), dtype=np.float64)
        wide[:, :, ::2] = c.rotations
        r = pg.Pipeline(self.model).repair(wide[:, :, ::2], c.states.astype(np.int64), times=c.times,
                                           root_translation=c.root_translation.astype(np.float64),
                                           positions=c.positions)
        np.testing.assert_array_equal(bits(r.rotations), bits(self.result.rotations))
        np.testing.assert_array_equal(r.labels, self.result.labels)
        self.assertEqual(r.converted, ["rotations", "states", "root_translation"])
        listed = pg.Pipeline(self.model).repair(self.clip.rotations.tolist(), times=list(self.clip.times))
        self.assertEqual(listed.converted, ["rotations", "times"])

    def test_pipelines_of_one_model_are_independent(self):
        other = pg.read_kinect2_csv(KINECT_OTHER)
        # the other recording's skeleton has other proportions, but the same joints: run it
        # over this model too, interleaved frame by frame with this one
        a, b = pg.Pipeline(self.model), pg.Pipeline(self.model)
        n = min(len(self.clip), len(other))
        la, lb = [], []
        for f in range(n):
            la.append(a.process(self.clip.rotations[f], self.clip.times[f], self.clip.states[f],
                                self.clip.root_translation[f], self.clip.positions[f]).labels)
            lb.append(b.process(other.rotations[f], other.times[f], other.states[f],
                                other.root_translation[f], other.positions[f]).labels)
        np.testing.assert_array_equal(np.stack(la), self.result.labels[:n])
        alone = pg.Pipeline(self.model).repair(other.rotations[:n], other.states[:n], times=other.times[:n],
                                               root_translation=other.root_translation[:n],
                                               positions=other.positions[:n])
        np.testing.assert_array_equal(np.stack(lb), alone.labels)
        self.assertEqual(a.frames_processed, n)

    def test_threads_run_pipelines_of_one_model(self):
        results = [None] * 4

        def work(i):
            results[i] = repair_clip(pg.Pipeline(self.model), self.clip)

        threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        for r in results:
            np.testing.assert_array_equal(bits(r.rotations), bits(self.result.rotations))

    def test_the_gil_is_released_during_a_whole_clip_call(self):
        # the main thread must get to run while the other thread is inside repair(): with the
        # GIL held there, it could run only after repair() returned (a long switch interval
        # keeps the interpreter from handing the GIL over between Python steps instead).
        # Running then, it finds the pipeline busy: a second call is refused, not raced.
        c, k = self.clip, 200
        times = np.concatenate([c.times + i * (c.times[-1] - c.times[0] + 1 / 30) for i in range(k)])
        rotations, states = np.tile(c.rotations, (k, 1, 1)), np.tile(c.states, (k, 1))
        pipeline, started, span = pg.Pipeline(self.model), threading.Event(), {}

        def work():
            started.set()
            span["start"] = time.perf_counter()
            pipeline.repair(rotations, states, times=times)
            span["end"] = time.perf_counter()

        interval = sys.getswitchinterval()
        sys.setswitchinterval(10.0)
        try:
            t = threading.Thread(target=work)
            t.start()
            started.wait()
            main_ran = time.perf_counter()
            with self.assertRaisesRegex(RuntimeError, "already running in another thread"):
                pipeline.process(c.rotations[0], 0.0)
            refused = time.perf_counter()
            t.join()
        finally:
            sys.setswitchinterval(interval)
        self.assertLess(refused, span["end"])
        self.assertLess(main_ran, span["end"])
        self.assertEqual(pipeline.frames_processed, len(times))

    def test_nan_and_zero_quaternions_are_labelled_not_raised(self):
        c = self.clip
        rotations = c.rotations.copy()
        wrist = c.skeleton.index_of("WristLeft")
        rotations[60:70, wrist] = np.nan
        rotations[80:85, wrist] = 0.0
        r = pg.Pipeline(self.model).repair(rotations, c.states, times=c.times, root_translation=c.root_translation)
        self.assertTrue(np.isfinite(r.rotations).all())
        self.assertTrue((r.labels[60:70, wrist] == int(pg.Label.missing)).all())
        self.assertTrue((r.labels[80:85, wrist] != int(pg.Label.confident)).all())
        np.testing.assert_allclose(np.linalg.norm(r.rotations, axis=2), 1.0, atol=1e-4)

    def test_reset_starts_a_new_stream(self):
        p = pg.Pipeline(self.model)
        repair_clip(p, self.clip)
        continued = repair_clip(p, self.clip)  # the clip again: time goes backwards, the history is full
        p.reset()
        fresh = repair_clip(p, self.clip)
        np.testing.assert_array_equal(bits(fresh.rotations), bits(self.result.rotations))
        self.assertFalse(np.array_equal(bits(continued.rotations), bits(self.result.rotations)))

    def test_cache_round_trip(self):
        with tempfile.TemporaryDirectory() as work:
            path = os.path.join(work, "db.pgdb")
            self.db.save(path)
            loaded = pg.Database.load(path)
        self.assertEqual(loaded.sample_count, self.db.sample_count)
        self.assertEqual(loaded.skeleton.joint_names, self.db.skeleton.joint_names)
        r = repair_clip(pg.Pipeline(pg.PipelineModel(loaded, limits=self.db.limits)), self.clip)
        np.testing.assert_array_equal(bits(r.rotations), bits(self.result.rotations))

    def test_stream_csv_round_trip(self):
        # a recording written as a stream CSV and read back: the same arrays (the writer's shortest
        # float form reads back exactly), so the same repair
        with tempfile.TemporaryDirectory() as work:
            path = os.path.join(work, "stream.csv")
            pg.write_stream_csv(path, self.clip)
            with open(path) as f:
                header = [line.strip() for line in f if not line.startswith("#")][0]
            self.assertEqual(header, "frame,time_s,joint,state,qw,qx,qy,qz,px,py,pz")
            back = pg.read_stream_csv(path, self.clip.skeleton)
            with self.assertRaisesRegex(pg.Error, r"stream.csv:\d+: .*joint"):
                pg.read_stream_csv(path, pg.layouts.nite2())
        np.testing.assert_array_equal(back.states, self.clip.states)
        np.testing.assert_array_equal(back.times, self.clip.times)
        np.testing.assert_array_equal(back.positions, self.clip.positions)
        self.assertIsNone(back.confidence)
        r = pg.Pipeline(self.model).repair_clip(back)
        np.testing.assert_array_equal(r.labels, self.result.labels)
        np.testing.assert_allclose(back.rotations, self.clip.rotations, atol=1e-6)

    def test_model_config(self):
        exact = pg.PipelineModel(self.db, config=pg.PipelineConfig(search_work_limit=0, history_frames=0))
        self.assertEqual(exact.config.search_work_limit, 0)
        self.assertEqual(exact.config.history_frames, 0)
        self.assertEqual(self.model.config.search_work_limit, 1000)
        self.assertIn("search_work_limit=0, history_frames=0", repr(exact.config))
        r = repair_clip(pg.Pipeline(exact), self.clip)
        self.assertFalse(r.from_history.any())
        self.assertTrue(self.result.from_history.any() or self.result.search_complete.all())

    def test_settings(self):
        self.assertEqual(pg.Settings.defaults().validate(), "")
        self.assertEqual(pg.Settings.paper().validate(), "")
        self.assertEqual(pg.PipelineConfig().validate(), "")
        paper = pg.Settings.paper()
        self.assertEqual(paper.range_of_motion, pg.RangeOfMotionTest.every_joint)
        self.assertEqual(paper.to_config().history_frames, 0)
        self.assertEqual(pg.Settings(frame_rate_hz=60).to_config().history_frames, 1800)
        model = pg.PipelineModel(self.db, config=paper)
        self.assertEqual(model.config.top_k, 1)
        self.assertTrue(model.config.range_of_motion_cue)
        self.assertIn("Settings::blended_matches = 0", pg.Settings(blended_matches=0).validate())
        with self.assertRaisesRegex(pg.Error, r"Settings::history_s = -1: expected a number in 0..3600"):
            pg.PipelineModel(self.db, config=pg.Settings(history_s=-1))
        with self.assertRaisesRegex(pg.Error, r"PipelineConfig::top_k = 12: expected an integer in 1..8"):
            pg.PipelineModel(self.db, config=pg.PipelineConfig(top_k=12))  # was clamped to 8 without a word
        with self.assertRaisesRegex(TypeError, "Settings: no setting 'top_k'"):
            pg.Settings(top_k=3)


class BvhClipWithFaults(unittest.TestCase):
    """A CMU clip left out of the database, a broken elbow and a wrist the sensor lost."""

    def test_equals_the_cpp_pipeline(self):
        source = os.path.join(CMU, "13_26.bvh")
        clip = pg.read_bvh(source)
        names = clip.skeleton.joint_names
        elbow, wrist = names.index("rForeArm"), names.index("lHand")
        broken = clip.rotations.copy()
        broken[300:360, elbow] = [0.7071068, 0.0, 0.0, 0.7071068]  # the forearm turned a quarter about x at once
        with tempfile.TemporaryDirectory() as work:
            faulty = os.path.join(work, "faulty.bvh")
            pg.write_bvh(faulty, clip.skeleton, broken, clip.root_translation, clip.frame_rate_hz, like=clip)
            states_csv = os.path.join(work, "states.csv")
            with open(states_csv, "w") as f:
                f.write("frame,joint,state\n")
                for frame in range(500, 560):
                    f.write(f"{frame},lHand,missing\n")
            rotations, labels, replaced = run_reference(work, "--input", faulty, "--states", states_csv,
                                                        "--exclude", source)
            clip = pg.read_bvh(faulty)
            states = pg.read_states_csv(states_csv, clip.skeleton, len(clip))
        self.assertEqual(int(states[510, wrist]), int(pg.JointState.missing))
        db = pg.Database.from_folders([CMU], clip.skeleton, frame_rate_hz=clip.frame_rate_hz, exclude=[source])
        self.assertNotIn(source, db.files)
        r = pg.Pipeline(db).repair(clip.rotations, states, times=clip.times, root_translation=clip.root_translation)
        self.assertTrue(np.all(r.labels[500:560, wrist] == int(pg.Label.missing)))
        self.assertGreater(np.count_nonzero(r.labels[300:360, elbow] != int(pg.Label.confident)), 10)
        self.assertTrue(r.replaced[500:560, wrist].all())
        np.testing.assert_array_equal(bits(rotations), bits(r.rotations))
        np.testing.assert_array_equal(labels, r.labels)
        np.testing.assert_array_equal(replaced, r.replaced)


class DatabaseOfClips(unittest.TestCase):
    def test_clips_in_memory_give_the_folder_database(self):
        clip, folder_db = kinect_setup()
        files = sorted(os.path.join(CMU, f) for f in os.listdir(CMU) if f.endswith(".bvh"))
        db = pg.Database.from_clips([pg.read_bvh(f) for f in files], clip.skeleton, frame_rate_hz=clip.frame_rate_hz)
        self.assertEqual(db.sample_count, folder_db.sample_count)
        self.assertEqual(db.files, folder_db.files)
        a = repair_clip(pg.Pipeline(db), clip)
        b = repair_clip(pg.Pipeline(folder_db), clip)
        np.testing.assert_array_equal(bits(a.rotations), bits(b.rotations))

    def test_own_arrays(self):
        clip, _ = kinect_setup()
        own = pg.Clip(clip.skeleton, clip.rotations, clip.root_translation, frame_rate_hz=30.0, source="mine")
        self.assertEqual((len(own), own.states.shape, own.times[2]), (len(clip), clip.states.shape, 2 / 30))
        db = pg.Database.from_clips([own], clip.skeleton, mirror=False)
        self.assertEqual(db.clip_names, ["mine"])
        self.assertGreater(db.sample_count, 100)
        self.assertEqual(db.source(5)[0], "mine")
        with self.assertRaisesRegex(pg.Error, "mine.*nite2.*cannot be retargeted"):
            pg.Database.from_clips([own], pg.layouts.nite2())
        with self.assertRaisesRegex(ValueError, r"rotations: expected shape \(frames, 25, 4\)"):
            pg.Clip(clip.skeleton, clip.rotations[:, :3])


class Vocabulary(unittest.TestCase):
    def test_skeleton(self):
        s = pg.layouts.kinect_v2()
        self.assertEqual((s.name, s.joint_count, len(s)), ("kinect_v2", 25, 25))
        self.assertEqual(s.parents[0], -1)
        self.assertTrue(all(0 <= p < j for j, p in enumerate(s.parents) if j > 0))
        self.assertEqual(len(s.joint_names), 25)
        left = s.find("ShoulderLeft")
        self.assertGreaterEqual(left, 0)
        self.assertEqual(s.joint_names[s.mirrors[left]], "ShoulderRight")
        self.assertEqual(s.find("Tail"), -1)
        with self.assertRaisesRegex(pg.Error, "Tail"):
            s.index_of("Tail")
        self.assertIn(left, s.children(s.parents[left]))
        with self.assertRaises(IndexError):
            s.children(25)
        self.assertEqual((pg.layouts.nite2().joint_count, pg.layouts.azure_kinect().joint_count), (15, 32))

    def test_forward_kinematics(self):
        s = pg.layouts.kinect_v2()
        rest = np.tile(np.array([0, 0, 0, 1], np.float32), (25, 1))
        np.testing.assert_allclose(pg.forward_kinematics(s, rest), s.rest_positions_m, atol=1e-6)
        # the root turned half a turn about +Y: every joint mirrored through the vertical axis
        turned = rest.copy()
        turned[0] = [0, 1, 0, 0]
        p = pg.forward_kinematics(s, turned[None], np.zeros((1, 3), np.float32))
        np.testing.assert_allclose(p[0][:, [0, 2]], -s.rest_positions_m[:, [0, 2]], atol=1e-5)

    def test_enums(self):
        self.assertEqual(pg.Label(1), pg.Label.low)
        self.assertEqual(int(pg.Label.missing), 2)
        self.assertEqual(pg.LABEL_NAMES[int(pg.Label.low)], "low")
        self.assertEqual(pg.CUE_NAMES[int(pg.Cue.range_of_motion)], "range_of_motion")
        self.assertEqual(int(pg.JointState.inferred), 1)


class BadInput(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.clip, cls.db = kinect_setup()
        cls.pipeline = pg.Pipeline(cls.db)

    def test_wrong_shapes_and_types(self):
        p, c = self.pipeline, self.clip
        with self.assertRaisesRegex(ValueError, r"rotations: expected shape \(frames, 25, 4\), got \(154, 24, 4\)"):
            p.repair(c.rotations[:, :24])
        with self.assertRaisesRegex(ValueError, r"states: expected shape \(154, 25\)"):
            p.repair(c.rotations, c.states[:10])
        with self.assertRaisesRegex(ValueError, r"times: expected shape \(154,\)"):
            p.repair(c.rotations, times=c.times[1:])
        with self.assertRaisesRegex(TypeError, "states: expected integers, got dtype float64"):
            p.repair(c.rotations, c.states.astype(np.float64))
        with self.assertRaisesRegex(TypeError, "rotations: expected numbers"):
            p.repair(np.full((2, 25, 4), "x"))
        bad = c.states.copy()
        bad[3, 4] = 7
        with self.assertRaisesRegex(ValueError, "value 7 at flat index 79 is not a JointState"):
            p.repair(c.rotations, bad)
        wraps = c.states.astype(np.int64)
        wraps[0, 0] = 258  # would be 2 (missing) after a cast to uint8
        with self.assertRaisesRegex(ValueError, "states: values from 0 to 258, expected JointState values"):
            p.repair(c.rotations, wraps)
        with self.assertRaisesRegex(ValueError, "frame_rate_hz: expected a positive number"):
            p.repair(c.rotations, frame_rate_hz=0.0)
        with self.assertRaisesRegex(ValueError, r"rotations: expected shape \(25, 4\)"):
            p.process(c.rotations, 0.0)
        with self.assertRaisesRegex(TypeError, "PipelineConfig: no setting 'top_kk'"):
            pg.PipelineConfig(top_kk=3)

    def test_bad_out(self):
        p, c = self.pipeline, self.clip
        with self.assertRaisesRegex(ValueError, "out: expected a writeable C-contiguous float32.*got dtype float64"):
            p.repair(c.rotations, out=np.zeros(c.rotations.shape))
        read_only = np.zeros_like(c.rotations)
        read_only.flags.writeable = False
        with self.assertRaisesRegex(ValueError, "read-only"):
            p.repair(c.rotations, out=read_only)
        both = np.zeros((len(c) + 1, 25, 4), np.float32)
        both[1:] = c.rotations
        with self.assertRaisesRegex(ValueError, "overlaps the rotations partially"):
            p.repair(both[1:], out=both[:-1])
        self.assertEqual(p.frames_processed, 0)  # nothing ran

    def test_setup_errors_carry_the_library_message(self):
        with tempfile.TemporaryDirectory() as work:
            path = os.path.join(work, "broken.bvh")
            with open(path, "w") as f:
                f.write("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
            with self.assertRaises(pg.Error) as e:
                pg.read_bvh(path)
            self.assertEqual(e.exception.file, path)
            self.assertEqual(e.exception.line, 4)
            self.assertTrue(str(e.exception).startswith(path + ":4: "), str(e.exception))
            self.assertIsInstance(e.exception, RuntimeError)
            with self.assertRaisesRegex(pg.Error, "not a directory"):
                pg.Database.from_folders(os.path.join(work, "none"), self.clip.skeleton)
            with self.assertRaisesRegex(pg.Error, "no usable .bvh file"):
                pg.Database.from_folders(work, self.clip.skeleton)
            with self.assertRaisesRegex(pg.Error, "broken.bvh"):
                pg.Database.from_folders(work, self.clip.skeleton, skip_bad_files=False)
            with self.assertRaisesRegex(pg.Error, "db.pgdb"):
                pg.Database.load(os.path.join(work, "db.pgdb"))
        with self.assertRaisesRegex(pg.Error, "13_26.bvh"):
            pg.read_kinect2_csv(os.path.join(CMU, "13_26.bvh"))
        with self.assertRaisesRegex(pg.Error, "limit"):
            pg.PipelineModel(self.db, limits=pg.LimitTable.defaults_for(pg.layouts.nite2()))


if __name__ == "__main__":
    unittest.main()
