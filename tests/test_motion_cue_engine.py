"""The second detection cue wired in: learned tracks followed by their flow, and the engine's use of them.

The learned detector is replaced by a stub that returns the objects' true boxes, so that these tests do
not depend on FastestDet recognising drawn shapes; the motion field is the default detector's own.
"""

from __future__ import annotations

import dataclasses
import hashlib

import cv2
import numpy as np
import pytest

from motionscope.detector import MotionField
from motionscope.engine import Engine, EngineSettings
from motionscope.recognition.learned import LearnedBox
from motionscope.recognition.motion_cue import ENGINE_CUE, LearnedTracks, propagate_box
from motionscope.sources import open_source
from motionscope.synthetic import SyntheticObject, make_sequence


def _field(flow=(0.0, 0.0), residual=(0.0, 0.0), prewarp=None, size=(200, 160), scale=(1.0, 1.0)):
    w, h = size
    rng = np.random.default_rng(0)
    return MotionField(
        flow=np.broadcast_to(np.float32(flow), (h, w, 2)).copy(),
        residual=np.broadcast_to(np.float32(residual), (h, w, 2)).copy(),
        prewarp=np.eye(3) if prewarp is None else np.asarray(prewarp, float),
        gray=(rng.random((h, w)) * 255).astype(np.uint8),
        noise=0.5,
        scale=scale,
    )


def test_propagation_follows_the_flow_and_undoes_the_prewarp():
    # The current frame's pixel p is at p + flow in the pre-warped reference: the object moved by -flow.
    moved = propagate_box(_field(flow=(-3.0, 1.0)), (50.0, 40.0, 90.0, 100.0))
    assert moved == pytest.approx((53.0, 39.0, 93.0, 99.0), abs=1e-4)
    # Reference pre-warped by a 5 px pan and no flow left: the object moved with the pan.
    pan = [[1, 0, 5.0], [0, 1, 0], [0, 0, 1]]
    moved = propagate_box(_field(prewarp=pan), (50.0, 40.0, 90.0, 100.0))
    assert moved == pytest.approx((55.0, 40.0, 95.0, 100.0), abs=1e-4)
    # Working size half the output size: the box is measured at working size, moved in output pixels.
    moved = propagate_box(_field(flow=(-2.0, 0.0), scale=(2.0, 2.0)), (100.0, 80.0, 180.0, 200.0))
    assert moved == pytest.approx((104.0, 80.0, 184.0, 200.0), abs=1e-4)


def test_tracks_match_by_overlap_keep_their_id_and_are_dropped_after_missed_runs():
    tracks = LearnedTracks(first_id=500, max_missed=2)
    person = LearnedBox((50.0, 40.0, 90.0, 120.0), "person", "person", 0.8)
    chair = LearnedBox((120.0, 40.0, 160.0, 80.0), "chair", "other", 0.9)
    weak = LearnedBox((10.0, 10.0, 30.0, 50.0), "person", "person", 0.35)  # under the cue's median 0.4
    tracks.observe([person, chair, weak])
    assert list(tracks.tracks) == [500]  # only classes that move, scored as the cue needs, start tracks
    field = _field(flow=(-1.0, 0.0), residual=(-1.0, 0.0))
    for _ in range(3):
        tracks.advance(field)
    track = tracks.tracks[500]
    assert len(track.samples) == 3
    assert track.box == pytest.approx((52.0, 40.0, 92.0, 120.0), abs=1e-4)  # placed, then moved twice
    # The next run sees it a little further on: same track, the detector's box.
    tracks.observe([LearnedBox((53.0, 41.0, 93.0, 121.0), "person", "person", 0.7)])
    assert list(tracks.tracks) == [500] and tracks.tracks[500].box == (53.0, 41.0, 93.0, 121.0)
    # A box far away is a new track; the old one survives one missed run, not two.
    far = LearnedBox((150.0, 60.0, 190.0, 140.0), "person", "person", 0.7)
    tracks.observe([far])
    assert sorted(tracks.tracks) == [500, 501]
    tracks.observe([far])
    assert sorted(tracks.tracks) == [501]
    tracks.reset()
    assert tracks.tracks == {}


def _moving_patch(box, own, size=(200, 160)):
    """A field where the pixels of ``box`` moved ``own`` px against a still, textured background."""
    field = _field(size=size)
    x1, y1, x2, y2 = (int(v) for v in box)
    # Residual points back to where a pixel came from: an object that moved by ``own`` has -own.
    field.residual[y1:y2, x1:x2] = (-own[0], -own[1])
    field.flow[y1:y2, x1:x2] = (-own[0], -own[1])
    return field


def test_an_object_seen_moving_stays_an_object_while_the_detector_keeps_it():
    # A person moves against its surroundings for a window of the cue's frames, then stands still (or
    # the camera follows it exactly); a parked car beside it never moves. The detector sees both on
    # every run.
    person = LearnedBox((60.0, 40.0, 100.0, 120.0), "person", "person", 0.8)
    parked = LearnedBox((130.0, 60.0, 180.0, 100.0), "car", "vehicle", 0.8)
    kept = LearnedTracks(dataclasses.replace(ENGINE_CUE, z=8.0))
    forgotten = LearnedTracks(dataclasses.replace(ENGINE_CUE, z=8.0, keep_moved=False))
    window = ENGINE_CUE.window
    for tracks in (kept, forgotten):
        for frame in range(2 * window):
            tracks.observe([person, parked])
            tracks.advance(_moving_patch(person.box, (2.0, 0.0) if frame < window else (0.0, 0.0)))
            found = tracks.cue([])
            if frame == window - 1:  # moving: both report it, on its motion
                (cue,) = found
                assert cue.box == person.box and "moving against its surroundings (z" in cue.why
        # The last window of samples is all still: only the rule that keeps a moved object reports it.
        if tracks is kept:
            (cue,) = found
            assert cue.box == person.box and cue.significance < 1.0 and "earlier" in cue.why
        else:
            assert found == []
    # The person leaves the detector's view: two runs without it end the track, and the rule with it.
    kept.observe([parked])
    kept.observe([parked])
    kept.advance(_moving_patch(person.box, (0.0, 0.0)))
    assert kept.cue([]) == []


def test_a_track_takes_the_whole_object_the_detector_scored_below_a_part_of_it():
    # A skater's track; the next run scores his upper body above four other people and his whole
    # body below them (sixth): the track takes the whole body, the part does not start a track.
    skater = LearnedBox((140.0, 190.0, 190.0, 270.0), "person", "person", 0.7)
    tracks = LearnedTracks(first_id=1, max_tracks=4)
    tracks.observe([skater])
    upper = LearnedBox((149.0, 183.0, 194.0, 239.0), "person", "person", 0.75)
    whole = LearnedBox((143.0, 193.0, 189.0, 280.0), "person", "person", 0.45)
    others = [
        LearnedBox((300.0 + 40 * i, 180.0, 330.0 + 40 * i, 280.0), "person", "person", 0.8 - 0.1 * i)
        for i in range(4)
    ]  # scored 0.8, 0.7, 0.6, 0.5: the upper body (0.75) is among the best four, the whole body not
    tracks.observe(others[:3] + [upper] + [others[3], whole])
    assert tracks.tracks[1].box == whole.box
    # The best four: three others and the upper body, which continued the skater's track as his whole.
    assert sorted(t.box for t in tracks.tracks.values()) == sorted([whole.box] + [o.box for o in others[:3]])
    # A larger box that does not hold the matched one (a neighbour) is not taken.
    tracks = LearnedTracks(first_id=1, max_tracks=4)
    tracks.observe([skater])
    beside = LearnedBox((170.0, 150.0, 260.0, 300.0), "person", "person", 0.45)
    tracks.observe(others[:3] + [upper, others[3], beside])
    assert tracks.tracks[1].box == upper.box


def test_a_learned_object_on_pixels_fixed_to_the_image_is_not_added():
    # A car printed in a broadcaster's logo (or the camera car's own bonnet) stays put while the camera
    # moves, so it moves against the scene around it; once the detector's motion field says those
    # pixels are fixed to the image, the cue does not add it. A car moving the same way elsewhere is.
    logo_car = LearnedBox((20.0, 10.0, 60.0, 40.0), "car", "vehicle", 0.8)
    other = LearnedBox((120.0, 80.0, 160.0, 120.0), "car", "vehicle", 0.8)

    def run(fixed_box):
        tracks = LearnedTracks(dataclasses.replace(ENGINE_CUE, z=8.0))
        found = []
        for _ in range(ENGINE_CUE.window):
            tracks.observe([logo_car, other])
            field = _moving_patch(logo_car.box, (2.0, 0.0))
            x1, y1, x2, y2 = (int(v) for v in other.box)
            field.residual[y1:y2, x1:x2] = field.flow[y1:y2, x1:x2] = (-2.0, 0.0)
            if fixed_box is not None:
                fixed = np.zeros(field.gray.shape, bool)
                fx1, fy1, fx2, fy2 = fixed_box
                fixed[fy1:fy2, fx1:fx2] = True
                field = dataclasses.replace(field, fixed=fixed)
            tracks.advance(field)
            found = tracks.cue([])
        return sorted(c.box for c in found)

    assert run(None) == [logo_car.box, other.box]
    assert run((10, 5, 70, 45)) == [other.box]  # the logo fixed: its car is not an object
    assert run((10, 5, 35, 45)) == [logo_car.box, other.box]  # under half of its box fixed: still one


def test_a_learned_track_takes_over_the_object_a_motion_track_loses():
    # A person the motion evidence has (motion track 3, its box a little larger than the detector's)
    # slows down and its motion track drops out of the report; the detector still sees the person.
    person = LearnedBox((60.0, 40.0, 100.0, 120.0), "person", "person", 0.8)
    parked = LearnedBox((130.0, 60.0, 180.0, 100.0), "car", "vehicle", 0.8)  # never a motion box
    motion_box = (56.0, 36.0, 104.0, 126.0)  # IoU 0.74 with the person's learned box
    still = _moving_patch(person.box, (0.0, 0.0))
    tracks = LearnedTracks(dataclasses.replace(ENGINE_CUE, z=8.0))
    for _ in range(5):
        tracks.observe([person, parked])
        tracks.advance(still, [motion_box])
        assert tracks.cue([motion_box], motion_ids=[3]) == []  # the motion evidence has it
    for _ in range(3):  # lost by the motion evidence: the learned track reports it, frame after frame
        tracks.observe([person, parked])
        tracks.advance(still, [])
        (cue,) = tracks.cue([], motion_ids=[])
        assert cue.box == person.box and cue.motion_index is None and "motion track 3" in cue.why
    tracks.observe([person, parked])
    tracks.advance(still, [motion_box])
    assert tracks.cue([motion_box], motion_ids=[3]) == []  # the motion track is back
    # Without the motion boxes' ids (or with the rule off) nothing is handed over.
    off = LearnedTracks(dataclasses.replace(ENGINE_CUE, z=8.0, hand_off=False))
    for boxes, ids in [([motion_box], [3])] * 5 + [([], [])]:
        off.observe([person, parked])
        off.advance(still, boxes)
        found = off.cue(boxes, motion_ids=ids)
    assert found == []


def test_a_crop_look_places_the_tracks_it_sees_and_keeps_them_alive():
    tracks = LearnedTracks(first_id=500, max_missed=2)
    rider = LearnedBox((50.0, 40.0, 90.0, 120.0), "person", "person", 0.6)
    tracks.observe([rider])
    tracks.advance(_field(flow=(-6.0, 0.0), residual=(-6.0, 0.0)))  # placed by the run: not moved
    tracks.advance(_field(flow=(-6.0, 0.0), residual=(-6.0, 0.0)))  # the flow drags it 6 px right
    assert tracks.tracks[500].box == pytest.approx((56.0, 40.0, 96.0, 120.0), abs=1e-4)
    # A look at its crop finds the rider back where it is, and a bus of another class over it.
    seen = LearnedBox((48.0, 42.0, 88.0, 122.0), "person", "person", 0.9)
    bus = LearnedBox((40.0, 30.0, 120.0, 130.0), "bus", "vehicle", 0.9)
    far = LearnedBox((150.0, 40.0, 190.0, 120.0), "person", "person", 0.9)
    tracks.observe([])  # one whole-frame run misses it
    tracks.sighted([bus, far, seen])
    track = tracks.tracks[500]
    assert track.box == seen.box and track.missed == 0
    assert track.score == 0.6  # the whole-frame runs' score: a crop scores the same object higher
    tracks.observe([])  # seen in the crop, so one more missed run does not end it
    assert 500 in tracks.tracks
    tracks.sighted([far])  # nothing of it in this look: left as it is
    assert tracks.tracks[500].box == seen.box and tracks.tracks[500].missed == 1


def test_a_crop_look_starts_tracks_for_objects_no_track_has():
    # The whole-frame run sees a boat; a look at a crop sees, at several times the scale, a gull far
    # from it and a person on the boat.
    boat = LearnedBox((100.0, 100.0, 180.0, 140.0), "boat", "vehicle", 0.7)
    gull = LearnedBox((300.0, 20.0, 312.0, 30.0), "bird", "animal", 0.8)
    sailor = LearnedBox((130.0, 90.0, 142.0, 120.0), "person", "person", 0.9)
    weak = LearnedBox((20.0, 150.0, 30.0, 160.0), "dog", "animal", 0.2)  # under the tracks' score
    for crop_tracks in (True, False):
        tracks = LearnedTracks(first_id=500, crop_tracks=crop_tracks)
        tracks.observe([boat])
        tracks.sighted([gull, sailor, weak])
        boxes = sorted((t.label, t.box, t.score) for t in tracks.tracks.values())
        if crop_tracks:  # the gull is new; the sailor is the boat's (it overlaps its track)
            assert boxes == [("animal", gull.box, 0.8), ("vehicle", boat.box, 0.7)]
        else:
            assert boxes == [("vehicle", boat.box, 0.7)]


class BoxStub:
    """A learned detector that knows each frame's true boxes (by the frame's content) and finds
    nothing in a crop."""

    def __init__(self, frames, boxes, label="vehicle"):
        self.by_frame = {hashlib.sha1(f.tobytes()).hexdigest(): b for f, b in zip(frames, boxes, strict=True)}
        self.label = label
        self.calls = 0

    def detect(self, bgr):
        self.calls += 1
        found = self.by_frame.get(hashlib.sha1(np.ascontiguousarray(bgr).tobytes()).hexdigest(), [])
        return [LearnedBox(tuple(map(float, b)), "car", self.label, 0.8) for b in found]


def _run(tmp_path, velocity, overrides=None):
    """A panning camera (3 px/frame) over a textured world with one textured car moving at ``velocity``
    (frame pixels per frame); the motion tracker's gate raised out of reach unless ``overrides`` say
    otherwise, so that only the second cue can report anything."""
    objects = [SyntheticObject(centre=(160.0, 120.0), size=(70.0, 50.0), velocity=velocity, shape="rect")]
    seq = make_sequence(n_frames=28, size=(320, 240), motion="pan", objects=objects, seed=3, speed=3.0)
    for i, frame in enumerate(seq.frames):
        cv2.imwrite(str(tmp_path / f"{i:04d}.png"), frame)
    settings = EngineSettings(overrides=overrides if overrides is not None else {"min_track_score": "99"})
    engine = Engine(settings)
    stub = BoxStub(seq.frames, seq.boxes)
    engine.recogniser.object_model = stub
    results = list(engine.run(open_source(tmp_path)))
    return results, stub, seq


def test_a_followed_object_is_reported_by_the_appearance_cue(tmp_path):
    # Static in the image while the background streams past: the camera model explains it least.
    results, stub, seq = _run(tmp_path, velocity=(0.0, 0.0))
    assert stub.calls >= 3
    found = [(r.frame_index, d) for r in results for d in r.detections]
    assert found, "the followed car was not reported"
    assert all(d.track_id >= 1_000_000 for _, d in found)  # the cue's ids, apart from the tracker's
    first = min(i for i, _ in found)
    assert first <= 12  # a few frames of track are enough
    last_frame = [d for i, d in found if i == results[-1].frame_index]
    assert len(last_frame) == 1
    d = last_frame[0]
    assert d.label == "vehicle" and "learned detector" in d.why and "z " in d.why
    x1, y1, x2, y2 = seq.boxes[-1][0]
    assert d.box == pytest.approx((x1, y1, x2, y2), abs=4)
    # The cue's work on its tracks is its own stage, every frame; the detector's runs are `learned`.
    timed = [r.timings_ms for r in results[2:]]
    assert all(t["cue"] > 0 for t in timed)
    assert all(t["cue"] + t["learned"] <= t["recognition"] for t in timed)


class CropStub(BoxStub):
    """As :class:`BoxStub` with a wrong class on the whole frame, and on a crop a box of the right
    class over the crop's middle (where :func:`~motionscope.recognition.learned.object_crop` puts
    the object)."""

    def detect(self, bgr):
        whole = super().detect(bgr)
        if whole:
            return [LearnedBox(b.box, "person", "person", b.score) for b in whole]
        h, w = bgr.shape[:2]
        return [LearnedBox((w / 6, h / 6, 5 * w / 6, 5 * h / 6), "boat", "vehicle", 0.8)]


def test_a_cue_found_object_takes_its_class_from_a_look_at_its_crop(tmp_path):
    objects = [SyntheticObject(centre=(160.0, 120.0), size=(70.0, 50.0), velocity=(0.0, 0.0), shape="rect")]
    seq = make_sequence(n_frames=28, size=(320, 240), motion="pan", objects=objects, seed=3, speed=3.0)
    for i, frame in enumerate(seq.frames):
        cv2.imwrite(str(tmp_path / f"{i:04d}.png"), frame)
    engine = Engine(EngineSettings(overrides={"min_track_score": "99"}))
    engine.recogniser.object_model = CropStub(seq.frames, seq.boxes)
    results = list(engine.run(open_source(tmp_path)))
    found = [d for r in results for d in r.detections]
    assert found and all(d.label == "vehicle" for d in found)
    last = results[-1].detections
    assert len(last) == 1 and last[0].label == "vehicle"
    assert (
        "class from its crop (person on the whole frame)" in last[0].why and "learned detector" in last[0].why
    )


def test_a_parked_car_under_a_panning_camera_is_not_reported(tmp_path):
    # The car is fixed in the world: it moves in the image exactly as the background does.
    results, stub, _ = _run(tmp_path, velocity=(-3.0, -0.9))
    assert stub.calls >= 3
    assert [d for r in results for d in r.detections] == []


def test_heuristics_recogniser_has_no_second_cue(tmp_path):
    frame = np.zeros((48, 64, 3), np.uint8)
    engine = Engine(EngineSettings(recogniser="heuristics"))
    assert engine.recogniser.learned_tracks is None and engine.recogniser.object_model is None
    cv2.imwrite(str(tmp_path / "0.png"), frame)
    cv2.imwrite(str(tmp_path / "1.png"), frame)
    assert all(r.detections == [] for r in engine.run(open_source(tmp_path)))


def _run_small(tmp_path, velocity, fine_work_px=None):
    """As :func:`_run`, on a 1280x720 frame with a 32x24 px car: 8x6 working px, smoothed into the
    road by the working-size flow."""
    objects = [SyntheticObject(centre=(640.0, 360.0), size=(32.0, 24.0), velocity=velocity, shape="rect")]
    seq = make_sequence(n_frames=24, size=(1280, 720), motion="pan", objects=objects, seed=5, speed=4.0)
    for i, frame in enumerate(seq.frames):
        cv2.imwrite(str(tmp_path / f"{i:04d}.png"), frame)
    # The detector runs on every frame: between runs the working-size flow moves a box this small
    # with the road, off the car (see LearnedTracks.advance); what is tested is the measurement.
    engine = Engine(EngineSettings(overrides={"min_track_score": "99", "cue_every_n_frames": "1"}))
    engine.recogniser.object_model = BoxStub(seq.frames, seq.boxes)
    if fine_work_px is not None:
        engine.recogniser.learned_tracks.fine_work_px = fine_work_px
    return list(engine.run(open_source(tmp_path))), seq


def test_a_small_moving_car_is_measured_on_its_own_crop_and_reported(tmp_path):
    results, seq = _run_small(tmp_path, velocity=(3.0, 0.0))
    found = [r for r in results[12:] if any("learned detector" in d.why for d in r.detections)]
    assert len(found) >= 8
    # Measured on the working-size flow alone, the same car never moves against the road.
    coarse, _ = _run_small(tmp_path, velocity=(3.0, 0.0), fine_work_px=0.0)
    assert not any("learned detector" in d.why for r in coarse for d in r.detections)


def test_a_small_parked_car_measured_finely_is_not_reported(tmp_path):
    # Fixed in the world: it moves in the image as the background does (the pan at speed 4).
    results, _ = _run_small(tmp_path, velocity=(-4.0, -1.2))
    assert not any(d.why and "learned detector" in d.why for r in results for d in r.detections)


def test_cue_fine_px_setting_reaches_the_tracks_and_is_checked(tmp_path):
    from motionscope.errors import OptionError

    engine = Engine(EngineSettings(overrides={"cue_fine_px": "24"}))
    assert engine.recogniser.learned_tracks.fine_work_px == 24.0
    with pytest.raises(OptionError, match="cue_fine_px"):
        Engine(EngineSettings(overrides={"cue_fine_px": "-1"}))


@pytest.mark.parametrize(
    ("key", "value", "reaches"),
    [
        ("cue_window", "15", lambda tracks: tracks.settings.window == 15),
        ("cue_appearance_level", "0", lambda tracks: tracks.appearance_level == 0.0),
        ("cue_groups", "false", lambda tracks: tracks.groups is False),
        ("cue_crop_tracks", "false", lambda tracks: tracks.crop_tracks is False),
    ],
)
def test_the_cues_settings_reach_the_tracks_and_are_checked(key, value, reaches):
    from motionscope.errors import OptionError

    assert reaches(Engine(EngineSettings(overrides={key: value})).recogniser.learned_tracks)
    with pytest.raises(OptionError, match=key):
        Engine(EngineSettings(overrides={key: "2"}))


def _rider_on_water(offset: tuple[int, int]):
    """Two gray frames of faint, changing ripples with a textured 20x24 rider that moves ``offset``."""
    rng = np.random.default_rng(3)
    water = [
        cv2.GaussianBlur((110 + 12 * rng.random((160, 200))).astype(np.uint8), (7, 7), 2) for _ in range(2)
    ]
    rider = cv2.GaussianBlur(rng.integers(0, 255, (24, 20)).astype(np.uint8), (3, 3), 0.8)
    previous, current = water
    previous[50:74, 60:80] = rider
    current[50 + offset[1] : 74 + offset[1], 60 + offset[0] : 80 + offset[0]] = rider
    return previous, current


@pytest.mark.parametrize("level", [0.5, 0.0])
def test_a_learned_track_follows_its_object_by_its_look_where_the_flow_loses_it(level):
    # On a fast pan over water the flow is wrong: it says the rider moved 40 px right; it moved
    # 5 px left and 3 down. The track's patch of the last frame is found where the rider is.
    previous, current = _rider_on_water((-5, 3))
    tracks = LearnedTracks(first_id=500, appearance_level=level)
    tracks.observe([LearnedBox((60.0, 50.0, 80.0, 74.0), "person", "person", 0.8)])
    tracks.advance(_field(), gray=previous)  # placed by the run
    tracks.advance(_field(flow=(-40.0, 0.0)), gray=current)
    if level:
        assert tracks.tracks[500].box == pytest.approx((55.0, 53.0, 75.0, 77.0), abs=1.0)
    else:  # by the flow alone
        assert tracks.tracks[500].box == pytest.approx((100.0, 50.0, 120.0, 74.0), abs=1e-4)


def test_following_by_look_keeps_the_flow_where_it_is_right_or_nothing_looks_like_the_object():
    from motionscope.recognition.motion_cue import follow_by_appearance

    previous, current = _rider_on_water((-5, 3))
    box = (60.0, 50.0, 80.0, 74.0)
    # The flow close to the truth: its place correlates well, and it is kept as it is.
    near = (55.4, 52.6, 75.4, 76.6)
    assert follow_by_appearance(previous, current, box, near) == near
    # The rider gone (only water in the current frame): nothing correlates, the flow's box stays.
    rng = np.random.default_rng(9)
    water = cv2.GaussianBlur((110 + 12 * rng.random((160, 200))).astype(np.uint8), (7, 7), 2)
    far = (100.0, 50.0, 120.0, 74.0)
    assert follow_by_appearance(previous, water, box, far) == far
    # A box reaching out of the last frame has no patch to look for.
    assert follow_by_appearance(previous, current, (-10.0, 50.0, 10.0, 74.0), far) == far


def test_a_motion_box_holding_one_learned_object_alone_is_that_objects():
    # A cyclist's motion box takes in his shadow (twice his width); FastestDet sees only him in it.
    cyclist = LearnedBox((100.0, 60.0, 130.0, 120.0), "person", "person", 0.8)
    with_shadow, agreeing, far = (
        (90.0, 55.0, 200.0, 125.0),
        (98.0, 58.0, 132.0, 122.0),
        (300.0, 60.0, 340.0, 120.0),
    )

    def sole(found, boxes=(far, with_shadow, agreeing), groups=True):
        tracks = LearnedTracks(first_id=500, groups=groups)
        tracks.observe(found)
        tracks.advance(_field(size=(400, 200)))  # the run's frame: nothing moves
        return {k: [t.box for t in objects] for k, objects in tracks.sole_objects(list(boxes)).items()}

    # Only the box it lies in without agreeing: an agreeing box is the grown boxes' case.
    assert sole([cyclist]) == {1: [cyclist.box]}
    # Another learned object of another class in the box: it may hold more than the one object (a
    # rider and his horse, a paraglider and his canopy).
    canopy = LearnedBox((160.0, 40.0, 210.0, 70.0), "kite", "other", 0.9)
    horse = LearnedBox((150.0, 60.0, 195.0, 120.0), "horse", "animal", 0.7)
    assert sole([cyclist, canopy]) == {} and sole([cyclist, horse]) == {}
    weak_kite = LearnedBox(canopy.box, "kite", "other", 0.2)  # under the tracks' score: not counted
    assert sole([cyclist, weak_kite]) == {1: [cyclist.box]}
    # A second, weaker box on the cyclist himself (IoU >= 0.5) is the same object, not another one.
    twin = LearnedBox((102.0, 62.0, 132.0, 121.0), "person", "person", 0.6)
    assert sole([cyclist, twin]) == {1: [cyclist.box]}
    # Two people riding together move as one motion box, and the detector tells them apart: the box
    # holds both (``groups``); without it, neither.
    friend = LearnedBox((150.0, 60.0, 180.0, 120.0), "person", "person", 0.7)
    assert sole([cyclist, friend]) == {1: [cyclist.box, friend.box]}
    assert sole([cyclist, friend], groups=False) == {}
    # A weaker box holding both is theirs, not one of them: it is not taken for either, and as a box
    # nested with theirs it keeps them from being a group (DAVIS drift-turn at 12 fps: a car's box
    # holding FastestDet's boxes of its front and its back).
    both = LearnedBox((98.0, 58.0, 182.0, 122.0), "person", "person", 0.5)
    assert sole([cyclist, friend, both]) == {}
    # Two people far apart in one large motion box (parallax, a flood of motion) are not a group
    # moving as one: one of them may be standing there.
    wide = (90.0, 55.0, 390.0, 125.0)
    far_walker = LearnedBox((340.0, 60.0, 370.0, 120.0), "person", "person", 0.7)
    assert sole([cyclist, far_walker], boxes=(wide,)) == {}
    assert sole([cyclist, friend], boxes=(wide,)) == {0: [cyclist.box, friend.box]}  # side by side
    # A cyclist seen from above is a person box and a bicycle box, each half of him: a person
    # overlapping one vehicle (or animal) is its rider, one object of the better-scored one's class.
    rider = LearnedBox((100.0, 60.0, 130.0, 100.0), "person", "person", 0.8)
    bicycle = LearnedBox((102.0, 85.0, 128.0, 122.0), "bicycle", "vehicle", 0.6)
    assert sole([rider, bicycle]) == {1: [(100.0, 60.0, 130.0, 122.0)]}
    # A weaker box of its class lying mostly inside another is that object's part (a person's upper
    # body), not a second member: the object alone (uav-bike1: the rider's upper body in his box, half
    # the bicycle in the bicycle's box).
    upper_body = LearnedBox((104.0, 60.0, 128.0, 85.0), "person", "person", 0.5)
    assert sole([cyclist, upper_body]) == {1: [cyclist.box]}
    half_bicycle = LearnedBox((104.0, 100.0, 126.0, 121.0), "bicycle", "vehicle", 0.5)
    assert sole([rider, bicycle, upper_body, half_bicycle]) == {1: [(100.0, 60.0, 130.0, 122.0)]}
    # Of another class it is another object: nothing is the box's alone.
    ball = LearnedBox(upper_body.box, "sports ball", "other", 0.5)
    assert sole([cyclist, ball]) == {}
    # The better-scored one inside a weaker box of its class is the object, the weaker one the same
    # object boxed with what is around it (uav-wakeboard5: the rider, and him with his spray).
    strong_upper_body = LearnedBox(upper_body.box, "person", "person", 0.9)
    assert sole([cyclist, strong_upper_body], boxes=(far, with_shadow)) == {1: [strong_upper_body.box]}
    # The gear people stand on moves with them: a surfboard in the box is the person's, not another
    # object (uav-wakeboard5: the spray beside the rider boxed as one); beside a car it is another.
    board = LearnedBox((150.0, 100.0, 198.0, 124.0), "surfboard", "other", 0.6)
    assert sole([cyclist, board]) == {1: [cyclist.box]}
    car = LearnedBox(cyclist.box, "car", "vehicle", 0.8)
    assert sole([car, board]) == {}
    # A moving object only partly in the box (a third of it) is a neighbour the box touches, not a
    # second object it holds; one mostly inside is (of another class: no group, so neither).
    neighbour = LearnedBox((180.0, 60.0, 240.0, 120.0), "car", "vehicle", 0.7)
    assert sole([cyclist, neighbour]) == {1: [cyclist.box]}
    parked = LearnedBox((160.0, 60.0, 205.0, 120.0), "car", "vehicle", 0.7)  # 8/9 inside
    assert sole([cyclist, parked]) == {}


def test_two_objects_apart_in_one_motion_box_are_a_group_though_one_agrees_with_it():
    # indoor-video/bedroom: two children jumping on a bed, apart, in one motion box; the girl's box
    # agrees with it (IoU 0.37) and the bed FastestDet sees overlaps it.
    motion = (22.0, 0.0, 495.0, 480.0)
    girl = LearnedBox((290.0, 26.0, 531.0, 463.0), "person", "person", 0.91)
    boy = LearnedBox((30.0, 0.0, 198.0, 453.0), "person", "person", 0.88)
    bed = LearnedBox((10.0, 322.0, 783.0, 535.0), "bed", "other", 0.88)

    def sole(found, box=motion):
        tracks = LearnedTracks(first_id=500, groups=True)
        tracks.observe(found)
        tracks.advance(_field(size=(960, 540)))
        return {k: [t.box for t in objects] for k, objects in tracks.sole_objects([box]).items()}

    assert sole([girl, boy, bed]) == {0: [girl.box, boy.box]}
    # An object of another class lying in the motion box beside them may be a third thing that moves.
    ball = LearnedBox((220.0, 300.0, 270.0, 350.0), "sports ball", "other", 0.8)
    assert sole([girl, boy, ball]) == {}
    # Furniture there does not move by itself: not another mover.
    chair = LearnedBox(ball.box, "chair", "other", 0.8)
    assert sole([girl, boy, chair]) == {0: [girl.box, boy.box]}
    # Close together they are not apart: the box agreeing with one of them is hers (DAVIS stroller:
    # a woman and the stroller FastestDet calls a person, 3 px apart).
    close = LearnedBox((120.0, 0.0, 287.0, 453.0), "person", "person", 0.88)
    assert sole([girl, close]) == {}
    # Nor are two small boxes in a large motion box (a bicycle FastestDet sees as two vehicles in
    # its rider's box: each under a quarter of it).
    rider_box = (560.0, 208.0, 602.0, 248.0)
    wheels = LearnedBox((556.0, 225.0, 585.0, 245.0), "car", "vehicle", 0.6)
    frame_part = LearnedBox((588.0, 204.0, 600.0, 216.0), "car", "vehicle", 0.5)
    agreeing = LearnedBox((562.0, 210.0, 600.0, 246.0), "bench", "other", 0.5)
    assert sole([wheels, frame_part, agreeing], box=rider_box) == {}


class FixedRun:
    """A learned detector that finds the same boxes wherever it looks."""

    def __init__(self, found):
        self.found = found

    def detect(self, image):
        return list(self.found)


def _recognise_once(found, motion, mask, **settings):
    """One frame (flat gray, 400x200) through a recogniser whose detector finds ``found``: the
    detections and the mask :meth:`draw_learned_objects` makes of ``mask``."""
    from motionscope.recognition.recogniser import Recogniser, RecogniserSettings
    from motionscope.results import CameraMotion

    frame = np.full((200, 400, 3), 110, np.uint8)
    rec = Recogniser(RecogniserSettings(object_view="frame", **settings))
    rec.object_model = FixedRun(found)
    detections, _ = rec.recognise(frame, [motion], CameraMotion(), motion=_field(size=(400, 200)))
    return detections, rec.draw_learned_objects(frame, detections, mask)


def test_a_box_at_the_border_the_detector_sees_nothing_in_is_not_reported():
    from motionscope.results import Detection

    # A light pole entering the view at the frame's top: motion evidence, but nothing the detector sees.
    mask = np.zeros((200, 400), np.uint8)
    mask[0:60, 30:50] = 255
    mask[80:140, 200:230] = 255
    pole = Detection(box=(30.0, 0.0, 50.0, 60.0), track_id=3)
    inside = Detection(box=(200.0, 80.0, 230.0, 140.0), track_id=4)
    person = LearnedBox((30.0, 0.0, 50.0, 58.0), "person", "person", 0.8)
    found, drawn = _recognise_once([], pole, mask)
    assert found == [] and not drawn[0:60, 30:50].any()
    assert drawn[80:140, 200:230].all()  # the mask of what is not in the box is kept
    kept, kept_mask = _recognise_once([], pole, mask, unseen_at_border=False)
    assert [d.box for d in kept] == [pole.box] and kept_mask is mask
    # Kept: an object the detector sees there (coming into view), a box away from the border.
    seen, _ = _recognise_once([person], pole, mask)
    assert [d.track_id for d in seen] == [3]
    away, _ = _recognise_once([], inside, mask)
    assert [d.track_id for d in away] == [4]
    # Without a motion field (the thesis profile's boxes, labelled by the learned recogniser): kept.
    from motionscope.recognition.recogniser import Recogniser, RecogniserSettings
    from motionscope.results import CameraMotion

    rec = Recogniser(RecogniserSettings(object_view="frame"))
    rec.object_model = FixedRun([])
    thesis_boxes, _ = rec.recognise(np.full((200, 400, 3), 110, np.uint8), [pole], CameraMotion())
    assert [d.track_id for d in thesis_boxes] == [3]


def test_a_box_left_out_clears_its_mask_but_not_where_a_reported_box_overlaps_it():
    from motionscope.boxes import clear_boxes, touches_border

    mask = np.full((100, 200), 255, np.uint8)
    out = clear_boxes(mask, [(0.0, 0.0, 60.0, 50.0)], [(40.0, 20.0, 90.0, 80.0)])
    assert not out[:50, :40].any() and not out[:20, 40:60].any()  # the box left out, outside the other
    assert out[20:50, 40:60].all() and out[50:, :].all() and out[:, 60:].all()
    assert mask.all() and clear_boxes(mask, [], [(0.0, 0.0, 10.0, 10.0)]) is mask
    assert touches_border((0.0, 30.0, 20.0, 60.0), 200, 100) and touches_border(
        (50.0, 30.0, 199.5, 60.0), 200, 100
    )
    assert not touches_border((2.0, 2.0, 197.0, 97.0), 200, 100)


def _drone_clip_results(clip: str, end: int):
    """The default profile's results on the first ``end`` frames of a moving-camera-boxes clip, each
    with its boxes and whether one of them finds the annotated target (IoU >= 0.5); skips without
    the data."""
    from motionscope import api
    from motionscope.motion.tracking import box_iou

    from .conftest import require_data

    video = require_data("moving-camera-boxes", clip, "video.mp4")
    truth = [[float(v) for v in line.split(",")] for line in video.with_name("gt.txt").read_text().split()]
    for result in api.detect(str(video), end=end):
        boxes = [d.box for d in result.detections]
        gt = np.array([truth[result.frame_index]])
        yield result.frame_index, boxes, bool(boxes) and box_iou(gt, np.array(boxes)).max() >= 0.5


def test_light_poles_at_the_border_of_a_drone_clip_are_not_objects():
    # moving-camera-boxes uav-car16, frames 0-39: a drone over a road; the light poles and clouds at
    # the frame's top edge, moving against the camera model (parallax), were boxes on 36 of 40 frames.
    at_border = target = 0
    for _, boxes, found in _drone_clip_results("uav-car16", 40):
        at_border += any(b[0] <= 1 or b[1] <= 1 for b in boxes)
        target += found
    assert at_border <= 3 and target >= 28, f"boxes at the border on {at_border} frames, target on {target}"


def test_a_wakeboarder_in_the_motion_box_of_his_spray_is_found():
    # moving-camera-boxes uav-wakeboard5, frames 44-73: a drone follows a wakeboarder; the motion box
    # holds him and his spray, which FastestDet boxes as a surfboard, or boxes him with it as a second,
    # weaker person. Both kept the motion box from being his: he was found on 12 of these 30 frames.
    found = sum(hit for k, _, hit in _drone_clip_results("uav-wakeboard5", 74) if k >= 44)
    assert found >= 25, f"the rider found on {found} of frames 44-73"


def test_the_recogniser_reports_a_sole_learned_object_with_its_box_class_and_mask():
    from motionscope.results import Detection

    mask = np.zeros((200, 400), np.uint8)
    mask[55:125, 90:200] = 255  # the cyclist and his shadow
    motion = Detection(box=(90.0, 55.0, 200.0, 125.0), track_id=3, label="vehicle")
    cyclist = LearnedBox((100.0, 60.0, 130.0, 120.0), "person", "person", 0.8)
    found, drawn = _recognise_once([cyclist], motion, mask, cue_sole_objects=True)
    kept, kept_mask = _recognise_once([cyclist], motion, mask, cue_sole_objects=False)
    assert len(found) == 1 and found[0].track_id == 3 and found[0].box == cyclist.box
    assert found[0].label == "person" and "the one object it sees in the motion box" in found[0].why
    assert drawn[60:120, 100:130].all() and not drawn[:, 131:].any() and not drawn[:, :99].any()
    assert kept[0].box == motion.box and kept_mask is mask


def test_the_recogniser_reports_each_member_of_a_group_that_one_motion_box_holds():
    from motionscope.results import Detection

    # Two people walking side by side from above: one motion box for both, with their shadows.
    mask = np.zeros((200, 400), np.uint8)
    mask[50:150, 80:240] = 255
    motion = Detection(box=(80.0, 50.0, 240.0, 150.0), track_id=3, label="vehicle")
    walker = LearnedBox((90.0, 60.0, 120.0, 130.0), "person", "person", 0.8)
    other_walker = LearnedBox((150.0, 62.0, 180.0, 132.0), "person", "person", 0.7)
    found, drawn = _recognise_once([walker, other_walker], motion, mask, cue_groups=True)
    kept, kept_mask = _recognise_once([walker, other_walker], motion, mask, cue_groups=False)
    assert sorted(d.box for d in found) == [walker.box, other_walker.box]
    assert [d.label for d in found] == ["person", "person"]
    # The first keeps the motion track (and its mask, cut to the walkers' enclosing box); the other
    # is the learned track's, and says which motion track it came from.
    first, second = found
    assert first.track_id == 3 and first.box == walker.box and second.track_id != 3
    assert all("2 person objects moving together" in d.why for d in found) and "motion track 3" in second.why
    assert drawn[60:132, 90:180].all() and not drawn[:, 181:].any() and not drawn[:, :89].any()
    assert not drawn[:59].any() and not drawn[133:].any()
    assert [d.box for d in kept] == [motion.box] and kept_mask is mask


def test_a_person_standing_on_an_added_vehicle_is_part_of_it():
    # DAVIS boat: FastestDet boxes the hull, and the fishermen on the deck above it, each on his own.
    from motionscope.recognition.motion_cue import CueBox, people_aboard

    def cue(box, label, score, track_id, motion_index=None):
        return CueBox(box, label, score, track_id, motion_index, 9.0, 30.0, "learned detector")

    hull = cue((123.0, 209.0, 498.0, 296.0), "vehicle", 0.6, 1)
    crew = cue((188.0, 171.0, 207.0, 192.0), "person", 0.5, 2)  # 17 px above the hull, 21 px tall
    (boat,) = people_aboard([hull, crew])
    assert boat.track_id == 1 and boat.box == (123.0, 171.0, 498.0, 296.0)
    # A person beside the vehicle, one far above it, or one only the motion evidence has are not aboard.
    beside = cue((510.0, 230.0, 530.0, 290.0), "person", 0.5, 3)
    above = cue((188.0, 120.0, 207.0, 141.0), "person", 0.5, 4)
    tightening = cue((188.0, 171.0, 207.0, 192.0), "person", 0.5, 5, motion_index=0)
    assert people_aboard([hull, beside, above, tightening]) == [hull, beside, above, tightening]
    assert people_aboard([crew]) == [crew]


def test_the_boats_crew_is_part_of_the_boat():
    # davis2016-train boat, frames 40-72: the fishermen on deck were reported as persons of their own
    # above the boat's box on most frames.
    from motionscope import api
    from motionscope.recognition.motion_cue import aboard

    from .conftest import require_data

    frames = require_data("davis2016-train", "JPEGImages", "480p", "boat")
    crew, boat = 0, 0
    for result in api.detect(str(frames), end=73):
        if result.frame_index < 40:
            continue
        vehicles = [d.box for d in result.detections if d.label == "vehicle"]
        people = [d.box for d in result.detections if d.label == "person"]
        boat += bool(vehicles)
        crew += any(aboard(p, v) for p in people for v in vehicles)
    assert boat >= 25 and crew == 0, f"boat on {boat} frames, crew apart on {crew}"


def test_a_person_overlapping_one_vehicle_or_animal_is_its_rider():
    from motionscope.recognition.motion_cue import LearnedTrack, riders_as_one

    rider = LearnedTrack(1, (100.0, 60.0, 130.0, 100.0), "person", 0.8, [])
    bicycle = LearnedTrack(2, (102.0, 85.0, 128.0, 122.0), "vehicle", 0.6, [])
    (one,) = riders_as_one([rider, bicycle])
    assert (one.track_id, one.label, one.score, one.box) == (1, "person", 0.8, (100.0, 60.0, 130.0, 122.0))
    horse = LearnedTrack(3, (90.0, 80.0, 160.0, 140.0), "animal", 0.9, [])
    (one,) = riders_as_one([rider, horse])  # the better-scored one's track and class
    assert (one.track_id, one.label, one.box) == (3, "animal", (90.0, 60.0, 160.0, 140.0))
    # A person between two cars is nobody's rider; nor is a person apart from the car.
    car, other_car = (
        LearnedTrack(4, (60.0, 70.0, 110.0, 110.0), "vehicle", 0.7, []),
        LearnedTrack(5, (120.0, 70.0, 170.0, 110.0), "vehicle", 0.7, []),
    )
    assert riders_as_one([rider, car, other_car]) == [rider, car, other_car]
    far = LearnedTrack(6, (300.0, 60.0, 340.0, 110.0), "vehicle", 0.7, [])
    assert riders_as_one([rider, far]) == [rider, far]


def test_boxes_side_by_side_are_neighbours_through_gaps_of_at_most_their_shortest_side():
    from motionscope.recognition.motion_cue import side_by_side

    walker = (100.0, 60.0, 130.0, 120.0)  # 30 px wide
    assert side_by_side([walker, (150.0, 60.0, 180.0, 120.0)])  # 20 px apart
    assert side_by_side([walker, (160.0, 60.0, 190.0, 120.0)])  # 30 px: the shortest side
    assert not side_by_side([walker, (161.0, 60.0, 191.0, 120.0)])
    # Through a chain: the third is far from the first but next to the second.
    assert side_by_side([walker, (150.0, 60.0, 180.0, 120.0), (200.0, 60.0, 230.0, 120.0)])
    assert not side_by_side([walker, (150.0, 60.0, 180.0, 120.0), (300.0, 60.0, 330.0, 120.0)])
    assert side_by_side([walker, (110.0, 130.0, 140.0, 190.0)])  # below it, 10 px apart
    assert side_by_side([walker]) and side_by_side([])


def test_the_bedroom_children_apart_are_two_boxes():
    # indoor-video/bedroom (no ground truth): from frame 81 on the two children jump apart on the bed.
    # Their motion box held both until the learned objects lying apart were taken for its objects.
    from motionscope import api

    from .conftest import require_data

    frames = require_data("indoor-video", "bedroom")
    apart = 0
    for result in api.detect(str(frames)):
        if not 81 <= result.frame_index <= 96:
            continue
        people = [d.box for d in result.detections if d.label == "person"]
        if len(people) == 2:
            (a, b) = sorted(people)
            apart += a[2] < b[0] and min(a[3] - a[1], b[3] - b[1]) > 200  # two children, side by side
    assert apart >= 8, f"two boxes on {apart} of frames 81-96"


def test_a_learned_samples_motions_are_displacements_and_a_cue_object_reports_its_own():
    # The residual flow maps the current frame to the reference: an object that moved 3 px right
    # and 1 px up against a still background has residual (-3, +1) in its box.
    from motionscope.recognition.motion_cue import (
        learned_motion_cue,
        measure_sample,
        own_motion,
        texture_mask,
    )

    field = _field(size=(200, 160))
    field.residual[:] = 0.0
    field.residual[60:100, 80:120] = (-3.0, 1.0)
    texture = texture_mask(field.gray[::2, ::2], 24.0)
    sample = measure_sample(field, texture, (80.0, 60.0, 120.0, 100.0), "person", 0.8)
    assert sample.object_motion == pytest.approx((3.0, -1.0))
    assert sample.background_motion == pytest.approx((0.0, 0.0))
    assert own_motion([sample]) == pytest.approx((3.0, -1.0)) and own_motion([]) == (0.0, 0.0)
    # The object the cue adds carries it (a motion box's ``motion`` is the same quantity).
    (found,) = learned_motion_cue({7: [sample] * 10}, [])
    assert found.motion_index is None and found.motion == pytest.approx((3.0, -1.0))
