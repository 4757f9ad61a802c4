"""Case-based reasoning (thesis 3.9): loader, 'two or more conditions' semantics, expected rules firing."""

from __future__ import annotations

import json

import numpy as np
import pytest

from motionscope.errors import InputError
from motionscope.recognition.cases import (
    TrackAspectHistory,
    TrackLabelSmoother,
    context_features,
    detection_features,
    evaluate_cases,
    load_case_base,
    motion_along_length,
    parse_case_base,
)
from motionscope.recognition.scene import CLASS_IDS
from motionscope.results import CameraMotion, Detection

W, H = 400, 300


@pytest.fixture(scope="module")
def case_base():
    return load_case_base()


def _scene(top="sky", middle="building", bottom="road"):
    m = np.zeros((H, W), np.uint8)
    m[: H // 3] = CLASS_IDS[top]
    m[H // 3 : 2 * H // 3] = CLASS_IDS[middle]
    m[2 * H // 3 :] = CLASS_IDS[bottom]
    return m


def _decide(case_base, det, scene_map, setting="outdoor", others=None, camera=None, learned=None):
    f = detection_features(
        det, (W, H), camera or CameraMotion(shift=2.0), others, scene_map, setting, learned
    )
    return evaluate_cases(case_base, f), f


def test_tall_narrow_on_road_is_person(case_base):
    det = Detection(box=(180, 120, 215, 230))  # 35 x 110, feet on the road
    decision, f = _decide(case_base, det, _scene())
    assert f["aspect"] > 3 and f["under_road"] > 0.5
    assert decision.label == "person"
    assert "tall-narrow-shape" in decision.why


def test_short_wide_on_road_is_vehicle(case_base):
    det = Detection(box=(100, 170, 260, 230))  # 160 x 60
    decision, _ = _decide(case_base, det, _scene(middle="road"))
    assert decision.label == "vehicle"
    assert "short-wide-shape" in decision.why and "wide-on-road" in decision.why


def test_fast_wide_mover_among_slow_ones_is_vehicle(case_base):
    car = Detection(box=(100, 150, 170, 200), motion=(12.0, 0.0))
    walkers = [
        Detection(box=(300, 120, 320, 180), motion=(1.0, 0.0)),
        Detection(box=(20, 120, 40, 180), motion=(1.5, 0)),
    ]
    decision, f = _decide(case_base, car, _scene(bottom="grass"), others=[car, *walkers])
    assert f["speed_vs_others"] > 2
    assert decision.label == "vehicle" and "fast-wide-mover" in decision.why


def test_small_object_on_water_is_animal(case_base):
    det = Detection(box=(190, 200, 230, 230))  # 40 x 30 on water
    decision, _ = _decide(case_base, det, _scene(top="tree", middle="water", bottom="water"))
    assert decision.label == "animal" and "small-on-water" in decision.why


def test_low_square_object_in_grass_is_animal(case_base):
    det = Detection(box=(150, 150, 250, 230))
    decision, _ = _decide(case_base, det, _scene(top="tree", middle="grass", bottom="grass"))
    assert decision.label == "animal" and "low-among-greenery" in decision.why


def test_small_object_in_sky_is_animal(case_base):
    det = Detection(box=(200, 30, 230, 50))
    decision, _ = _decide(case_base, det, _scene(top="sky", middle="sky"))
    assert decision.label == "animal" and "small-in-sky" in decision.why


def test_indoor_mover_is_person(case_base):
    det = Detection(box=(150, 100, 250, 220))
    decision, _ = _decide(case_base, det, _scene("ceiling", "wall", "floor"), setting="indoor")
    assert decision.label == "person" and "indoor-mover" in decision.why


def test_learned_evidence_dominates_when_present(case_base):
    det = Detection(box=(180, 120, 215, 230))  # person-shaped
    learned = {"person": 0.0, "vehicle": 0.0, "animal": 0.9, "other": 0.0}
    decision, _ = _decide(case_base, det, _scene(), learned=learned)
    assert decision.label == "animal" and "learned-animal" in decision.why


def test_a_tall_box_the_detector_calls_a_vehicle_is_a_car_seen_from_above(case_base):
    # A drone's car driving up the frame: its tight box is as tall as a standing person's.
    det = Detection(box=(180, 120, 205, 160))  # 25 x 40, aspect 1.6
    top_down = _scene(top="building", middle="building", bottom="building")

    def decide(learned):
        f = detection_features(det, (W, H), CameraMotion(shift=2.0), None, top_down, "outdoor", learned)
        f["track_aspect"] = 1.6
        return evaluate_cases(case_base, f)

    shape_only = decide(None)
    assert shape_only.label == "person" and "tall-over-track" in shape_only.why
    car = decide({"person": 0.0, "vehicle": 0.5, "animal": 0.0, "other": 0.3})
    assert car.label == "vehicle" and "learned-vehicle" in car.why
    assert not any(name in ("tall-narrow-shape", "tall-over-track") for name, _, _ in car.fired)
    # The detector sees a person on the "vehicle" too (a surfer on a board): not a vehicle.
    surfer = decide({"person": 0.3, "vehicle": 0.5, "animal": 0.0, "other": 0.0})
    assert surfer.label == "person"


def test_motion_along_length_compares_the_own_motion_with_the_longer_side():
    diag = float(np.hypot(W, H))
    tall = Detection(box=(180, 120, 205, 160), motion=(0.4, -6.0))  # 25 x 40 moving up its length
    assert motion_along_length(tall, diag) == pytest.approx(6.0 / np.hypot(0.4, 6.0))
    walker = Detection(box=(180, 120, 205, 160), motion=(5.0, 0.5))  # the same box moving sideways
    assert motion_along_length(walker, diag) == pytest.approx(0.5 / np.hypot(5.0, 0.5))
    wide = Detection(box=(100, 170, 260, 230), motion=(-8.0, 0.0))  # a car seen from the side
    assert motion_along_length(wide, diag) == pytest.approx(1.0)
    assert motion_along_length(Detection(box=(0, 0, 30, 33), motion=(5.0, 0.0)), diag) is None  # squarish
    assert motion_along_length(Detection(box=(180, 120, 205, 160), motion=(0.2, 0.2)), diag) is None  # still
    assert "motion_along" not in detection_features(Detection(box=(180, 120, 205, 160)), (W, H))


def test_a_tall_box_moving_along_its_length_is_a_car_seen_from_above(case_base):
    # uav-car14: a drone follows a car up a road; its box is taller than wide, as a standing person's,
    # but the car moves along its length and a person walks across it.
    top_down = _scene(top="building", middle="building", bottom="building")

    def decide(motion):
        det = Detection(box=(180, 120, 205, 160), motion=motion)
        f = detection_features(det, (W, H), CameraMotion(shift=2.0), None, top_down, "outdoor")
        f["track_aspect"] = 1.6
        return evaluate_cases(case_base, f)

    car = decide((0.3, -6.0))
    assert car.label == "vehicle" and "along-its-length" in car.why
    assert not any(name in ("tall-narrow-shape", "tall-over-track") for name, _, _ in car.fired)
    walker = decide((6.0, 0.3))
    assert walker.label == "person" and "tall-over-track" in walker.why
    # Among greenery the animal cases outweigh it: a deer walking along its length is no car.
    deer = Detection(box=(120, 150, 220, 220), motion=(-2.0, 0.1))  # 100 x 70
    decision, f = _decide(case_base, deer, _scene(top="tree", middle="grass", bottom="grass"))
    assert f["motion_along"] > 0.9 and "along-its-length" in [name for name, _, _ in decision.fired]
    assert decision.label == "animal"


def test_label_scores_are_normalised(case_base):
    decision, _ = _decide(case_base, Detection(box=(10, 10, 50, 50)), _scene())
    assert set(decision.scores) == {"person", "vehicle", "animal", "other"}
    assert sum(decision.scores.values()) == pytest.approx(1.0)


SEMANTICS = {
    "labels": ["person", "vehicle", "animal", "other"],
    "prior": {"other": 0.1},
    "cases": [
        {
            "name": "two-of-three",
            "conclusion": "person",
            "conditions": [
                {"feature": "a", "op": ">=", "value": 1},
                {"feature": "b", "op": "<", "value": 0},
                {"feature": "c", "op": "between", "value": [2, 3]},
            ],
        },
        {
            "name": "needs-learned",
            "conclusion": "animal",
            "requires": ["learned_animal"],
            "min_satisfied": 1,
            "conditions": [{"feature": "learned_animal", "op": ">", "value": 0.5}],
        },
    ],
}


def test_a_case_fires_only_when_two_or_more_conditions_hold():
    cb = parse_case_base(SEMANTICS)
    assert evaluate_cases(cb, {"a": 1, "b": 5, "c": 9}).label == "other"  # one of three
    two = evaluate_cases(cb, {"a": 1, "b": -1, "c": 9})
    assert two.label == "person" and two.fired == [("two-of-three", "person", pytest.approx(2 / 3))]
    three = evaluate_cases(cb, {"a": 1, "b": -1, "c": 2.5})
    assert three.fired[0][2] == pytest.approx(1.0)
    assert evaluate_cases(cb, {"a": 1}).label == "other"  # missing features do not hold


def test_required_features_gate_a_case():
    cb = parse_case_base(SEMANTICS)
    assert evaluate_cases(cb, {}).label == "other"
    assert evaluate_cases(cb, {"learned_animal": 0.8}).label == "animal"


@pytest.mark.parametrize(
    "mutate",
    [
        lambda d: d.pop("cases"),
        lambda d: d.update(cases=[]),
        lambda d: d["cases"][0].update(conclusion="robot"),
        lambda d: d["cases"][0]["conditions"][0].update(op="~"),
        lambda d: d["cases"][0]["conditions"][0].update(value="big"),
        lambda d: d["cases"][0]["conditions"][2].update(value=[1]),
        lambda d: d["cases"][0].update(min_satisfied=4),
        lambda d: d["cases"][0].pop("name"),
        lambda d: d["cases"][0].update(conditions=[]),
        lambda d: d.update(prior=[1, 2]),
    ],
)
def test_loader_rejects_malformed_case_bases(tmp_path, mutate):
    doc = json.loads(json.dumps(SEMANTICS))
    mutate(doc)
    p = tmp_path / "cb.json"
    p.write_text(json.dumps(doc))
    with pytest.raises(InputError):
        load_case_base(p)


def test_loader_rejects_non_json(tmp_path):
    p = tmp_path / "cb.json"
    p.write_text("cases: none")
    with pytest.raises(InputError):
        load_case_base(p)


def test_context_features_under_and_around():
    m = _scene(top="sky", middle="grass", bottom="road")
    f = context_features(m, (180, 160, 220, 205))  # feet just past the grass/road edge at row 200
    assert f["under_road"] > 0.5
    assert f["around_grass"] > 0.4
    f_scaled = context_features(m[::2, ::2], (180, 160, 220, 205), map_scale=(0.5, 0.5))
    assert f_scaled["under_road"] == pytest.approx(f["under_road"], abs=0.15)


def test_track_smoother_averages_per_track():
    s = TrackLabelSmoother(window=3)
    s.update(1, {"person": 1.0, "vehicle": 0.0})
    s.update(1, {"person": 1.0, "vehicle": 0.0})
    out = s.update(1, {"person": 0.0, "vehicle": 1.0})
    assert out["person"] == pytest.approx(2 / 3) and max(out, key=out.get) == "person"
    assert s.update(2, {"vehicle": 1.0}) == {"vehicle": 1.0}
    assert s.update(None, {"animal": 1.0}) == {"animal": 1.0}
    s.reset()
    assert s.update(1, {"vehicle": 1.0}) == {"vehicle": 1.0}


def test_unless_blocks_a_case():
    doc = json.loads(json.dumps(SEMANTICS))
    doc["cases"][0]["unless"] = [{"feature": "tall", "op": ">=", "value": 1}]
    cb = parse_case_base(doc)
    assert evaluate_cases(cb, {"a": 1, "b": -1}).label == "person"
    assert evaluate_cases(cb, {"a": 1, "b": -1, "tall": 2}).label == "other"
    doc["cases"][0]["unless"] = [{"feature": "tall", "op": "??", "value": 1}]
    with pytest.raises(InputError):
        parse_case_base(doc)


def test_tall_box_is_not_a_learned_vehicle(case_base):
    det = Detection(box=(180, 100, 215, 230))
    learned = {"person": 0.5, "vehicle": 0.9, "animal": 0.0, "other": 0.0}
    decision, _ = _decide(case_base, det, _scene(bottom="water"), learned=learned)
    assert decision.label == "person" and "learned-vehicle" not in [f[0] for f in decision.fired]


def test_wide_object_in_greenery_off_road_is_animal_not_vehicle(case_base):
    # A duck-shaped box (wide, 0.45 high per unit width) on weedy water that the colour rules call
    # grass: shape alone says vehicle, but vehicles keep to roads.
    det = Detection(box=(150, 160, 250, 205))
    decision, f = _decide(case_base, det, _scene(top="tree", middle="grass", bottom="grass"))
    assert f["around_green"] >= 0.45 and f["under_road"] < 0.1
    assert decision.label == "animal" and "wide-in-greenery-off-road" in decision.why
    # The same box on a road stays a vehicle.
    on_road, _ = _decide(case_base, det, _scene(top="sky", middle="road", bottom="road"))
    assert on_road.label == "vehicle"


def test_large_squat_fast_mover_is_not_an_animal(case_base):
    # A big, roughly square box away from roads (a player or rider filmed close, or a grazing animal):
    # standing still or walking it reads as an animal; crossing the image fast it does not.
    det = Detection(box=(120, 90, 270, 240))  # 150 x 150, 19 % of the frame
    scene = _scene(top="sky", middle="building", bottom="building")
    slow, f = _decide(case_base, det, scene)
    assert f["speed_pct"] == 0 and f["around_road"] < 0.3
    assert slow.label == "animal" and "large-squat-off-road" in slow.why
    fast_det = Detection(box=det.box, motion=(6.0, 0.0))  # 6 px/frame = 1.2 % of the 500 px diagonal
    fast, f = _decide(case_base, fast_det, scene)
    assert f["speed_pct"] >= 1.0
    assert "large-squat-off-road" not in [name for name, _, _ in fast.fired]
    assert fast.label != "animal"


def test_track_aspect_history_is_a_median_per_track():
    h = TrackAspectHistory(window=3, max_tracks=2)
    assert h.update(None, 2.0) is None  # no track id, no history
    assert h.update(1, 0.5) == 0.5
    assert h.update(1, 0.7) == pytest.approx(0.6)
    assert h.update(1, 3.0) == pytest.approx(0.7)  # one tall frame does not move the median far
    assert h.update(1, 3.0) == pytest.approx(3.0)  # the first 0.5 has left the 3-frame window
    assert h.update(2, 1.0) == 1.0
    h.update(3, 1.0)  # a third track: the oldest (1) is forgotten
    assert h.update(1, 0.8) == pytest.approx(0.8)
    h.reset()
    assert h.update(2, 0.4) == 0.4


def test_low_shape_over_the_track_off_road_is_animal(case_base):
    # A box that is near square in this frame (a duck turning, a dog looking up) but wide over its
    # track, on grass and buildings, not on a road.
    det = Detection(box=(150, 150, 210, 210))  # 60 x 60, 3 % of the frame
    scene = _scene(top="building", middle="building", bottom="grass")

    def decide(track_aspect, setting="outdoor", scene_map=scene, motion=(0.0, 0.0)):
        d = Detection(box=det.box, motion=motion)
        f = detection_features(
            d, (W, H), CameraMotion(shift=2.0), None, scene_map, setting, None, track_aspect
        )
        return evaluate_cases(case_base, f)

    fired = lambda decision: [name for name, _, _ in decision.fired]  # noqa: E731
    wide_track = decide(0.75)
    assert "low-over-track-off-road" in fired(wide_track) and wide_track.label == "animal"
    assert "low-over-track-off-road" not in fired(decide(None))  # no track: the case needs one
    assert "low-over-track-off-road" not in fired(decide(1.3))  # tall over the track: a person
    assert "low-over-track-off-road" not in fired(decide(0.45))  # long like a car or boat
    assert "low-over-track-off-road" not in fired(decide(0.75, setting="indoor"))
    on_road = _scene(top="building", middle="road", bottom="road")
    assert "low-over-track-off-road" not in fired(decide(0.75, scene_map=on_road))
    assert "low-over-track-off-road" not in fired(decide(0.75, motion=(6.0, 0.0)))  # fast: a rider


def test_tall_over_the_track_is_person_even_in_a_squat_frame(case_base):
    # A player caught squat (racket swing) on a court the colour rules cannot name: one frame's shape
    # reads as a large squat animal, the track's shape says person.
    det = Detection(box=(120, 90, 270, 240))  # 150 x 150
    scene = _scene(top="sky", middle="building", bottom="building")
    f = detection_features(det, (W, H), CameraMotion(), None, scene, "outdoor", None, 1.5)
    decision = evaluate_cases(case_base, f)
    assert decision.label == "person" and "tall-over-track" in decision.why
    no_track = evaluate_cases(
        case_base, detection_features(det, (W, H), CameraMotion(), None, scene, "outdoor")
    )
    assert no_track.label == "animal"
    # A long, low box in this frame is not made a person by its track.
    flat = Detection(box=(100, 180, 300, 230))  # aspect 0.25
    f = detection_features(flat, (W, H), CameraMotion(), None, scene, "outdoor", None, 1.5)
    assert "tall-over-track" not in [name for name, _, _ in evaluate_cases(case_base, f).fired]


def test_track_smoother_mean_is_numpys_mean_of_each_label():
    rng = np.random.default_rng(3)
    s = TrackLabelSmoother(window=15)
    history = []
    for _ in range(40):
        scores = {k: float(rng.random()) for k in ("person", "vehicle", "animal") if rng.random() < 0.8}
        history.append(scores)
        out = s.update(7, scores)
        window = history[-15:]
        labels = sorted({k for h in window for k in h})
        assert list(out) == labels
        for k in labels:
            assert out[k] == float(np.mean([h.get(k, 0.0) for h in window]))


def test_context_features_count_pixels_of_a_box_clipped_by_the_map():
    m = np.full((40, 40), CLASS_IDS["road"], np.uint8)
    m[:, 20:] = CLASS_IDS["grass"]
    # The box runs past the right and bottom edges: it is clipped to x 30..40, y 10..40.
    f = context_features(m, (30.0, 10.0, 55.5, 60.0))
    assert f["inside_grass"] == 1.0 and f["inside_road"] == 0.0
    # Ring: x 25..40 by y 0..40 without the box (10 x 30): 600 - 300 = 300 pixels, all grass.
    assert f["around_grass"] == 1.0
    # Under: the bottom eighth of the clipped box (30 // 8 = 3 rows); no rows below the map.
    assert f["under_grass"] == 1.0 and f["under_ground"] == 0.0
    f = context_features(m, (10.0, 10.0, 30.0, 20.0))
    assert f["inside_road"] == pytest.approx(0.5) and f["inside_grass"] == pytest.approx(0.5)
    assert f["under_road"] == pytest.approx(0.5) and f["under_ground"] == pytest.approx(0.5)


def test_condition_operators():
    from motionscope.recognition.cases import Condition

    x = {"v": 2.0}
    expected = {"<": False, "<=": True, ">": False, ">=": True, "==": True}
    for op, result in expected.items():
        assert Condition("v", op, 2.0).holds(x) is result
    assert Condition("v", "<", 3.0).holds(x) is True
    assert Condition("v", "between", (1.0, 2.0)).holds(x) is True
    assert Condition("v", "between", (2.5, 3.0)).holds(x) is False
    assert Condition("w", ">", 0.0).holds(x) is None


def test_low_wide_mover_indoors_is_animal_not_vehicle(case_base):
    # A rhino or bear filling the lower frame of an enclosure the colour rules call indoor: 220 x 120.
    det = Detection(box=(80, 140, 300, 260))
    indoors, _ = _decide(case_base, det, _scene("ceiling", "wall", "floor"), setting="indoor")
    assert indoors.label == "animal" and "low-wide-indoors" in indoors.why
    assert "short-wide-shape" not in [name for name, _, _ in indoors.fired]
    # The same box outdoors on a road is still a vehicle.
    outdoors, _ = _decide(case_base, det, _scene(middle="road"))
    assert outdoors.label == "vehicle" and "short-wide-shape" in outdoors.why


def test_squat_frame_of_an_upright_track_is_not_a_vehicle(case_base):
    # 160 x 100 on a road: one frame catches a dancer or a player squat; over the track they are upright.
    det = Detection(box=(100, 130, 260, 230))
    scene = _scene(middle="road")
    car = evaluate_cases(case_base, detection_features(det, (W, H), None, None, scene, "outdoor", None, 0.6))
    assert car.label == "vehicle" and "short-wide-shape" in car.why and "wide-on-road" in car.why
    dancer = evaluate_cases(
        case_base, detection_features(det, (W, H), None, None, scene, "outdoor", None, 1.1)
    )
    fired = [name for name, _, _ in dancer.fired]
    assert "short-wide-shape" not in fired and "wide-on-road" not in fired
    assert dancer.label != "vehicle"


def test_tall_box_on_a_road_is_not_wide_on_road(case_base):
    # 100 x 115 (aspect 1.15) with road below and around: three of the four conditions hold, but the
    # case is about a wide shape.
    det = Detection(box=(150, 115, 250, 230))
    decision, f = _decide(case_base, det, _scene(middle="road"))
    assert f["under_road"] >= 0.3 and f["around_road"] >= 0.2 and f["aspect"] > 0.8
    assert "wide-on-road" not in [name for name, _, _ in decision.fired]
    assert decision.label == "person"


def test_upright_track_among_greenery_is_not_a_low_animal(case_base):
    # A cyclist seen side-on from a drone: a square box (aspect 1.05) with trees and grass around.
    det = Detection(box=(180, 160, 220, 202))
    scene = _scene(top="tree", middle="grass", bottom="grass")
    dog = evaluate_cases(case_base, detection_features(det, (W, H), None, None, scene, "outdoor", None, 0.8))
    assert dog.label == "animal" and "low-among-greenery" in dog.why
    rider = evaluate_cases(
        case_base, detection_features(det, (W, H), None, None, scene, "outdoor", None, 1.05)
    )
    assert "low-among-greenery" not in [name for name, _, _ in rider.fired]
    assert rider.label == "person"
