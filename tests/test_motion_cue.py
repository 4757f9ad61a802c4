"""The second detection cue (learned objects moving against their surroundings), on synthetic tracks and flow."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from motionscope.recognition.motion_cue import (
    CueSettings,
    LearnedTrackSample,
    box_flow_motion,
    camera_displacement,
    colour_object_mask,
    grown_object_mask,
    learned_motion_cue,
    parts_of_added_objects,
    propagate_box,
    relative_motion,
    track_significance,
)


def _pan(dx: float, dy: float = 0.0) -> list[list[float]]:
    return [[1.0, 0.0, dx], [0.0, 1.0, dy], [0.0, 0.0, 1.0]]


def _track(
    n: int,
    label: str = "person",
    score: float = 0.7,
    camera: float = 5.0,
    own: float = 0.0,
    ring: bool = True,
    noise: float = 0.5,
    seed: int = 0,
    box=(100.0, 100.0, 140.0, 200.0),
) -> list[LearnedTrackSample]:
    """``n`` frames of a learned box; the camera pans ``camera`` px/frame, the object moves ``own`` px/frame
    on its own; the measured motions carry Gaussian noise of ``noise`` px."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        bg = np.array([camera, 0.0]) + rng.normal(0, noise, 2)
        obj = np.array([camera + own, 0.0]) + rng.normal(0, noise, 2)
        out.append(
            LearnedTrackSample(
                box=box,
                label=label,
                score=score,
                object_motion=(float(obj[0]), float(obj[1])),
                background_motion=(float(bg[0]), float(bg[1])) if ring else None,
                noise=noise,
                transform=_pan(camera),
            )
        )
    return out


def test_camera_displacement_of_a_pan_and_a_zoom():
    assert camera_displacement(_pan(3, -2), (50, 60)) == pytest.approx((3, -2))
    zoom = [[1.1, 0, 0], [0, 1.1, 0], [0, 0, 1]]
    assert camera_displacement(zoom, (100, 0)) == pytest.approx((10, 0))


def test_followed_subject_is_added_though_its_image_motion_is_small():
    # The camera follows the person: its image motion is ~0 while the background streams at 5 px/frame.
    track = _track(10, camera=5.0, own=-5.0)
    assert abs(np.mean([s.object_motion[0] for s in track])) < 1.0
    (cue,) = learned_motion_cue({7: track}, [])
    assert cue.motion_index is None and cue.track_id == 7 and cue.label == "person"
    assert cue.significance > 20 and "learned detector" in cue.why and "motion evidence alone" in cue.why


def test_parked_car_and_standing_person_are_not_detections():
    parked = _track(30, label="vehicle", camera=5.0, own=0.0, seed=1)
    standing = _track(30, label="person", camera=-2.0, own=0.0, seed=2)
    assert learned_motion_cue({1: parked, 2: standing}, []) == []
    z, _ = track_significance(parked)
    assert z < CueSettings().z


def test_static_objects_stay_out_over_many_seeds():
    # False additions from noise alone: z is |sum of n noise vectors| / (sigma sqrt n), a Rayleigh variable
    # (P(z > 4) = exp(-8) per track); 200 static tracks should give none.
    added = sum(len(learned_motion_cue({0: _track(15, own=0.0, seed=k)}, [])) for k in range(200))
    assert added == 0


def test_a_track_seen_moving_before_needs_no_significant_motion_now():
    standing = _track(15, camera=5.0, own=0.0, seed=3)
    assert learned_motion_cue({5: standing}, []) == []
    (cue,) = learned_motion_cue({5: standing}, [], moved={5})
    assert cue.track_id == 5 and cue.motion_index is None and "earlier" in cue.why
    # Only the tracks named: another static one stays out, and one a motion box has is not added.
    assert [c.track_id for c in learned_motion_cue({5: standing, 6: standing}, [], moved={5})] == [5]
    assert learned_motion_cue({5: standing}, [(100.0, 100.0, 140.0, 200.0)], moved={5})[0].motion_index == 0


def test_boat_on_textureless_water_uses_the_camera_model():
    # No texture around the boat: the ring is not measured, the camera model is the reference.
    boat = _track(12, label="vehicle", camera=3.0, own=1.5, ring=False, noise=0.3)
    assert relative_motion(boat[0])[0] == pytest.approx(1.5, abs=1.5)
    (cue,) = learned_motion_cue({3: boat}, [])
    assert cue.label == "vehicle" and cue.motion_index is None


def test_slow_drift_must_also_travel_a_share_of_the_box():
    # A very precise, slowly drifting box (0.1 px/frame, noise at the floor): 15 frames give 1.5 px, far
    # below 15 % of its 108 px diagonal, so it is not added however long the track is precise.
    drifting = _track(15, own=0.1, noise=0.0)
    assert track_significance(drifting)[0] > 1.0
    assert learned_motion_cue({0: drifting}, []) == []


def test_short_tracks_other_classes_and_weak_scores_say_nothing():
    moving = dict(camera=5.0, own=-5.0)
    assert learned_motion_cue({0: _track(3, **moving)}, []) == []  # fewer than min_samples
    assert learned_motion_cue({0: _track(10, label="other", **moving)}, []) == []  # a chair does not move
    assert learned_motion_cue({0: _track(10, score=0.2, **moving)}, []) == []


def test_agreeing_boxes_tighten_the_motion_box_and_covered_objects_are_not_added_twice():
    track = _track(10, camera=5.0, own=-5.0)  # learned box (100, 100, 140, 200)
    inflated = (90.0, 95.0, 150.0, 215.0)  # the motion box around the same person, looser
    far = (400.0, 100.0, 450.0, 200.0)
    (cue,) = learned_motion_cue({4: track}, [far, inflated])
    assert cue.motion_index == 1 and cue.box == (100.0, 100.0, 140.0, 200.0)
    assert "motion" in cue.why and "learned detector" in cue.why
    # A motion box that covers the object but does not contain the learned box: nothing added, nothing tightened.
    shifted = (120.0, 100.0, 160.0, 200.0)
    assert learned_motion_cue({4: track}, [shifted]) == []


def test_box_flow_motion_measures_the_box_and_its_ring():
    flow = np.zeros((120, 160, 2), np.float32)
    flow[..., 0] = -1.0  # the background moves left
    flow[40:80, 60:100] = (3.0, 0.5)  # the object
    rng = np.random.default_rng(0)
    flow += rng.normal(0, 0.2, flow.shape).astype(np.float32)
    obj, bg, noise = box_flow_motion(flow, (60, 40, 100, 80))
    assert obj == pytest.approx((3.0, 0.5), abs=0.05)
    assert bg == pytest.approx((-1.0, 0.0), abs=0.05)
    assert noise == pytest.approx(0.2, abs=0.05)
    texture = np.zeros((120, 160), bool)  # textureless surroundings: the ring is not measured
    obj, bg, noise = box_flow_motion(flow, (60, 40, 100, 80), texture=texture)
    assert bg is None and math.isinf(noise)


def _textured(h: int, w: int, seed: int) -> np.ndarray:
    """A smooth random texture (blurred noise) DIS can follow."""
    import cv2

    rng = np.random.default_rng(seed)
    return cv2.GaussianBlur(rng.integers(0, 255, (h, w)).astype(np.uint8), (5, 5), 1.5)


def _small_mover_pair(own: float, pan: float = 6.0):
    """A 1280x720 frame pair: the camera pans ``pan`` px; a 24x24 textured patch moves ``own`` px more."""
    scene = _textured(720, 1400, 1)
    patch = _textured(24, 24, 2)
    previous = scene[:, 40:1320].copy()
    current = scene[:, 40 + int(pan) : 1320 + int(pan)].copy()
    previous[400:424, 600:624] = patch
    current[400:424, 600 - int(pan) + int(own) : 624 - int(pan) + int(own)] = patch
    box = (600 - pan + own, 400.0, 624 - pan + own, 424.0)
    return current, previous, _pan(-pan), box


@pytest.mark.parametrize("own", [0.0, 4.0])
def test_fine_box_motion_sees_a_small_object_move_against_its_ring(own):
    from motionscope.recognition.motion_cue import fine_box_motion

    current, previous, transform, box = _small_mover_pair(own)
    obj, bg, noise = fine_box_motion(current, previous, transform, box)
    # Flow maps the current frame to the (camera-compensated) previous one: the object's is -own.
    assert bg == pytest.approx((0.0, 0.0), abs=0.3)
    assert obj[0] - bg[0] == pytest.approx(-own, abs=0.6)
    assert abs(obj[1] - bg[1]) < 0.6
    assert noise < 0.5


def test_fine_box_motion_refuses_crops_off_the_frame():
    from motionscope.recognition.motion_cue import fine_box_motion

    frame = _textured(100, 100, 3)
    assert fine_box_motion(frame, frame, _pan(0.0), (-50.0, -50.0, -40.0, -40.0)) is None


@pytest.mark.parametrize("size", [(128, 31), (300, 16), (96, 20), (20, 8)])
def test_dense_flow_survives_short_wide_images(size):
    """OpenCV's DIS kills the process on e.g. 128x31 images; DenseFlow pads them and returns a flow of the input's size."""
    from motionscope.dis import DenseFlow

    w, h = size
    image = _textured(h, w, 4)
    flow = DenseFlow("ultrafast").compute(image, np.roll(image, 1, 1))
    assert flow.shape == (h, w, 2) and flow.dtype == np.float32
    assert np.isfinite(flow).all()


def test_dense_flow_keeps_its_finest_scale_after_a_small_image():
    """OpenCV's DIS lowers its finest scale for good on a small image; DenseFlow restores it, so a
    later image gets the same flow as from a fresh instance."""
    from motionscope.dis import DenseFlow

    large = _textured(128, 128, 5)
    moved = np.roll(large, 2, 1)
    fresh = DenseFlow("ultrafast").compute(large, moved)
    used = DenseFlow("ultrafast")
    used.compute(_textured(40, 40, 6), _textured(40, 40, 6))
    assert used.finest_scale == 2
    np.testing.assert_array_equal(used.compute(large, moved), fresh)
    assert DenseFlow("ultrafast", finest_scale=0).finest_scale == 0


def test_box_flow_motion_core_of_a_box_past_the_field_edge_is_not_empty():
    # The box reaches past the field's right edge: its core (inner share left out) would start
    # beyond the last column; the median is taken over the last column instead of nothing.
    flow = np.full((40, 40, 2), 2.0, np.float32)
    obj, _, _ = box_flow_motion(flow, (39.0, 10.0, 60.0, 20.0), inner=0.2)
    assert obj == pytest.approx((2.0, 2.0))


def test_a_thin_followed_object_keeps_its_box_though_the_background_streams_through_it():
    # A rider the camera follows: still in the image, 14 px wide in a 40 px box whose rest is ground
    # streaming left 4 px a frame. The whole box's median flow is the ground's; its core's the rider's.
    from types import SimpleNamespace

    flow = np.zeros((120, 160, 2), np.float32)
    flow[..., 0] = 4.0  # the flow points back to where a pixel was: the ground came from 4 px right
    flow[30:90, 73:87] = 0.0  # the rider
    field = SimpleNamespace(flow=flow, scale=(1.0, 1.0), prewarp=np.eye(3))
    box = (60.0, 30.0, 100.0, 90.0)
    assert propagate_box(field, box) == pytest.approx(box)
    assert propagate_box(field, box, core=0.0) == pytest.approx((56.0, 30.0, 96.0, 90.0))


def _boat_on_water(h: int = 120, w: int = 160) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """Rippled blue water with a white hull (40x20 px) and a red cabin on it, and a learned box around
    both with some water in it."""
    rng = np.random.default_rng(1)
    frame = np.clip(rng.normal((150, 90, 30), 12, (h, w, 3)), 0, 255).astype(np.uint8)
    frame[60:80, 60:100] = (235, 235, 235)
    frame[50:60, 70:85] = (40, 40, 200)
    return frame, (52.0, 44.0, 108.0, 86.0)


def test_a_cue_found_objects_mask_is_the_colour_of_its_box_not_the_whole_box():
    frame, box = _boat_on_water()
    drawn = colour_object_mask(frame, box)
    assert drawn.shape == (42, 56)  # the box's pixel rectangle
    object_px = np.zeros(frame.shape[:2], bool)
    object_px[60:80, 60:100] = object_px[50:60, 70:85] = True
    truth = object_px[44:86, 52:108]
    iou = (drawn & truth).sum() / (drawn | truth).sum()
    assert iou > 0.8  # the filled box would be 0.48
    assert (truth.sum() / truth.size) < 0.5
    assert colour_object_mask(frame, (10.0, 10.0, 16.0, 40.0)) is None  # under 8 px a side
    assert colour_object_mask(frame, (0.0, 0.0, 160.0, 120.0)) is None  # no ring: the box stands


def test_draw_learned_objects_draws_each_cue_objects_colour_at_the_frame_edge_too():
    from motionscope.recognition.recogniser import Recogniser, RecogniserSettings
    from motionscope.results import Detection

    frame, box = _boat_on_water()
    # At the frame's edge with fractional corners (a box clipped differently by two roundings once
    # broke the run).
    edge = Detection(box=(120.4, 80.6, 160.7, 121.3), track_id=1_000_001)
    boat = Detection(box=box, track_id=1_000_000)
    motion_only = Detection(box=(0.0, 0.0, 30.0, 30.0), track_id=3)
    mask = np.zeros(frame.shape[:2], np.uint8)
    drawn = {}
    for mode in ("colour", "box", "none"):
        rec = Recogniser(RecogniserSettings(use_object_model=False, cue_mask=mode))
        rec.cue_track_ids = {boat.track_id, edge.track_id}
        drawn[mode] = rec.draw_learned_objects(frame, [boat, edge, motion_only], mask)
    assert drawn["none"] is mask and not mask.any()  # nothing drawn, the mask not copied
    assert drawn["box"][44:86, 52:108].all() and not drawn["box"][:30, :30].any()
    colour = drawn["colour"][44:86, 52:108] > 0
    assert 0.3 < colour.mean() < 0.7 and colour[20:30, 15:40].all()  # the hull, not the water around it


@pytest.mark.parametrize("size", [(120, 160), (480, 854)])  # every pixel, and every s-th scaled back
def test_a_grown_box_adds_the_objects_colour_joined_to_its_mask_and_no_other_patch(size):
    h, w = size
    f = h / 120
    rng = np.random.default_rng(2)
    frame = np.clip(rng.normal((60, 140, 60), 10, (h, w, 3)), 0, 255).astype(np.uint8)  # grass
    animal = (slice(int(40 * f), int(80 * f)), slice(int(50 * f), int(110 * f)))
    frame[animal] = (90, 90, 200)
    stray = (slice(int(40 * f), int(50 * f)), slice(int(115 * f), int(125 * f)))  # the same red, apart
    frame[stray] = (90, 90, 200)
    mask = np.zeros((h, w), np.uint8)
    flank = (slice(int(50 * f), int(70 * f)), slice(int(65 * f), int(90 * f)))  # what motion found
    mask[flank] = 255
    box = (45 * f, 35 * f, 130 * f, 85 * f)
    grown = grown_object_mask(frame, mask, box)
    x1, y1 = int(45 * f), int(35 * f)
    truth = np.zeros((h, w), bool)
    truth[animal] = True
    got = np.zeros((h, w), bool)
    got[y1 : y1 + grown.shape[0], x1 : x1 + grown.shape[1]] = grown
    iou = (got & truth).sum() / (got | truth).sum()
    assert iou > 0.9  # the flank alone: 0.21
    assert not got[stray].any()  # the patch of the same colour that does not touch the animal
    assert grown_object_mask(frame, np.zeros((h, w), np.uint8), box) is None  # nothing to learn from


def test_draw_learned_objects_grows_the_mask_of_a_grown_box_only():
    from motionscope.recognition.recogniser import Recogniser, RecogniserSettings
    from motionscope.results import Detection

    rng = np.random.default_rng(3)
    frame = np.clip(rng.normal((60, 140, 60), 10, (120, 160, 3)), 0, 255).astype(np.uint8)
    frame[40:80, 50:110] = (90, 90, 200)
    mask = np.zeros((120, 160), np.uint8)
    mask[50:70, 65:90] = 255
    rhino = Detection(box=(45.0, 35.0, 115.0, 85.0), track_id=7)
    rec = Recogniser(RecogniserSettings(use_object_model=False))
    assert rec.draw_learned_objects(frame, [rhino], mask) is mask  # not grown: nothing drawn
    rec.grown_track_ids = {7}
    drawn = rec.draw_learned_objects(frame, [rhino], mask)
    assert drawn[40:80, 50:110].mean() > 0.95 * 255 and not mask[40:50].any()
    assert not drawn[:35].any() and not drawn[:, :45].any()  # nothing outside the box


class StubCue:
    """Stands in for the recogniser's :class:`LearnedTracks`: finds the given cue boxes every frame."""

    def __init__(self, found=()):
        self.found = list(found)

    def observe(self, learned):
        pass

    def advance(self, *args, **kwargs):
        pass

    def cue(self, motion_boxes, tighten=False, motion_ids=None):
        return list(self.found)

    def sole_objects(self, motion_boxes):
        return {}


def test_motion_boxes_inside_an_added_object_are_its_parts_largest_first():
    rhino = (100.0, 100.0, 400.0, 300.0)
    person = (600.0, 100.0, 640.0, 200.0)
    flank, leg, far, straddling = (
        (150, 150, 300, 250),
        (320, 250, 350, 300),
        (700, 0, 750, 50),
        (350, 200, 450, 280),
    )
    parts = parts_of_added_objects([leg, far, flank, straddling], [person, rhino])
    assert parts == {1: [2, 0]}  # the flank, then the leg; half outside is not a part
    assert parts_of_added_objects([flank], []) == {}


def test_the_recogniser_reports_a_cue_found_object_and_its_motion_part_as_one():
    from motionscope.recognition.motion_cue import CueBox
    from motionscope.recognition.recogniser import Recogniser, RecogniserSettings
    from motionscope.results import CameraMotion, Detection

    class _NoBoxes:
        def detect(self, image):
            return []

    frame = np.full((240, 320, 3), 120, np.uint8)
    flank = Detection(box=(120.0, 90.0, 220.0, 170.0), track_id=3, points=500)
    results = {}
    for absorb in (True, False):
        rec = Recogniser(RecogniserSettings(object_view="frame", absorb_parts=absorb))
        why = "animal: learned detector (score 0.70) moving against its surroundings"
        found = CueBox((80.0, 60.0, 300.0, 200.0), "animal", 0.7, 1_000_000, None, 9.0, 30.0, why)
        rec.object_model, rec.learned_tracks = _NoBoxes(), StubCue([found])
        out, _ = rec.recognise(frame, [flank], CameraMotion(), motion=SimpleNamespace(scale=(1.0, 1.0)))
        results[absorb] = (out, set(rec.cue_track_ids))
    (one, one_ids), (two, two_ids) = results[True], results[False]
    assert len(two) == 2 and two_ids == {1_000_000}
    assert len(one) == 1 and one_ids == {3}  # its mask is drawn as the cue's object, under the motion track
    assert one[0].box == pytest.approx((80, 60, 300, 200)) and one[0].track_id == 3 and one[0].points == 500
    assert one[0].label == "animal" and "holds the motion box of its part (track 3)" in one[0].why


def test_the_masks_drawn_for_learned_objects_are_snapped_to_the_frames_edges_at_the_motion_scale():
    from motionscope.mask_edges import snap_mask_to_edges
    from motionscope.recognition.recogniser import Recogniser, RecogniserSettings
    from motionscope.results import CameraMotion, Detection

    rng = np.random.default_rng(4)
    frame = np.clip(rng.normal((60, 140, 60), 12, (240, 320, 3)), 0, 255).astype(np.uint8)
    cv2.ellipse(frame, (160, 120), (50, 35), 20, 0, 360, (40, 40, 200), -1)
    boat = Detection(box=(100.0, 75.0, 220.0, 165.0), track_id=1_000_001)
    mask = np.zeros((240, 320), np.uint8)
    drawn = {}
    for snap in (2.5, 0.0):
        rec = Recogniser(RecogniserSettings(use_object_model=False, learned_mask_snap=snap))
        rec.recognise(frame, [], CameraMotion(), motion=SimpleNamespace(scale=(2.0, 2.0)))
        rec.cue_track_ids = {boat.track_id}
        drawn[snap] = rec.draw_learned_objects(frame, [boat], mask)
    assert drawn[0.0][75:165, 100:220].any()
    want = snap_mask_to_edges(drawn[0.0], frame, [boat.box], radius=2.5 * 2.0)
    assert np.array_equal(drawn[2.5], want) and not np.array_equal(want, drawn[0.0])


def _recognise_with_cue(found, detections, frame_size=(320, 240)):
    """The recogniser's output when its cue finds ``found`` (CueBoxes) beside motion ``detections``."""
    from motionscope.recognition.recogniser import Recogniser, RecogniserSettings
    from motionscope.results import CameraMotion

    class _NoBoxes:
        def detect(self, image):
            return []

    frame = np.full((frame_size[1], frame_size[0], 3), 120, np.uint8)
    rec = Recogniser(RecogniserSettings(object_view="frame"))
    rec.object_model, rec.learned_tracks = _NoBoxes(), StubCue(found)
    out, _ = rec.recognise(frame, detections, CameraMotion(), motion=SimpleNamespace(scale=(1.0, 1.0)))
    return out, set(rec.cue_track_ids)


def test_a_cue_object_agreeing_with_a_motion_box_as_reported_is_that_object():
    from motionscope.recognition.motion_cue import CueBox
    from motionscope.results import Detection

    # The motion box (as grown to an older, looser learned box) and the cue's track box on one rhino.
    rhino = Detection(box=(40.0, 50.0, 250.0, 180.0), track_id=2, points=900)
    why = "animal: learned detector (score 0.58) moving against its surroundings"
    found = CueBox((70.0, 55.0, 280.0, 185.0), "animal", 0.58, 1_000_003, None, 9.0, 30.0, why)
    out, drawn = _recognise_with_cue([found], [rhino])
    assert len(out) == 1 and out[0].track_id == 2 and out[0].points == 900
    assert out[0].box == pytest.approx(found.box) and "track of the object" in out[0].why
    assert drawn == {2}  # its mask is drawn as the cue's object's was
    # Apart, both are reported.
    far = dataclasses.replace(rhino, box=(250.0, 150.0, 310.0, 230.0))
    out, drawn = _recognise_with_cue([found], [far])
    assert len(out) == 2 and drawn == {1_000_003}


def test_a_box_moved_past_the_frames_border_is_cut_to_the_frame():
    from motionscope.recognition.motion_cue import CueBox

    why = "person: learned detector (score 0.70), seen moving against its surroundings earlier"
    leaving = CueBox((280.0, 100.0, 350.0, 260.0), "person", 0.7, 1_000_001, None, 0.0, 0.0, why)
    gone = CueBox((330.0, 100.0, 380.0, 200.0), "person", 0.7, 1_000_002, None, 0.0, 0.0, why)
    out, _ = _recognise_with_cue([leaving, gone], [])
    assert [d.track_id for d in out] == [1_000_001]
    assert out[0].box == pytest.approx((280, 100, 320, 240))


def test_a_piece_beside_a_seen_object_moving_with_it_is_part_of_it():
    from motionscope.recognition.motion_cue import pieces_beside_objects

    body = (200.0, 120.0, 600.0, 380.0)  # the rhino the detector sees, right of a tree trunk
    head = (130.0, 210.0, 160.0, 270.0)  # left of the trunk, moving with it, nothing seen in it
    walker = (140.0, 150.0, 190.0, 380.0)  # a person the detector sees beside it
    moving, still = (-3.0, 0.5), (0.0, 0.0)
    assert pieces_beside_objects([body, head], [moving, (-2.4, 0.2)], [True, False]) == {0: [1]}
    # Not a piece: it moves otherwise; the detector sees an object in it; the larger box is not seen;
    # a motion not measured; below the object; too far from it.
    assert pieces_beside_objects([body, head], [moving, still], [True, False]) == {}
    assert pieces_beside_objects([body, walker], [moving, moving], [True, True]) == {}
    assert pieces_beside_objects([body, head], [moving, moving], [False, False]) == {}
    assert pieces_beside_objects([body, head], [None, moving], [True, False]) == {}
    low = (130.0, 360.0, 160.0, 440.0)
    assert pieces_beside_objects([body, low], [moving, moving], [True, False]) == {}
    far = (20.0, 210.0, 50.0, 270.0)
    assert pieces_beside_objects([body, far], [moving, moving], [True, False]) == {}


def test_the_rhinos_head_beyond_the_trunk_is_part_of_the_rhino():
    # davis2016-train-more rhino, frames 51-61: a tree trunk in front cuts the walking rhino's head off
    # its body; the head was a second box ("person") on every one of these frames.
    from motionscope import api

    from .conftest import require_data

    video = require_data("davis2016-train-more", "Videos", "rhino.mp4")
    apart = found = apart_late = 0
    cue_motions, head_motions = [], []
    for result in api.detect(str(video), end=76):
        boxes = [d.box for d in result.detections]
        if 51 <= result.frame_index < 62:
            found += any(b[0] < 150 and b[2] > 560 for b in boxes)  # head to tail
            apart += any(b[2] < 200 for b in boxes)  # a box left of the trunk alone
        if result.frame_index < 62:
            continue
        # Frames 62-75: the rhino is mostly a cue-found object (no motion box of its own); its head
        # was apart on 13 of these 14 frames.
        apart_late += any(b[2] < 200 for b in boxes)
        for d in result.detections:
            if d.points == 0 and "learned detector" in d.why:
                cue_motions.append(d.motion[0])
            elif d.box[2] < 200:
                head_motions.append(d.motion[0])
    assert found >= 7 and apart <= 4, f"rhino whole on {found} frames, head apart on {apart}"
    assert apart_late <= 9, f"head apart on {apart_late} of frames 62-75"
    # The cue's object reports the own motion it measured: walking left, as its head's motion box says.
    assert len(cue_motions) >= 5 and len(head_motions) >= 3
    assert max(cue_motions) < -0.3 and max(head_motions) < -0.3
