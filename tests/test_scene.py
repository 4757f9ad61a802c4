"""Scene parts and setting from colour rules (thesis 3.9, 4.2): synthetic images with known layouts."""

from __future__ import annotations

import numpy as np
import pytest

from motionscope.recognition.scene import (
    CLASS_IDS,
    SceneRules,
    SequenceSetting,
    decide_setting,
    indoor_layout,
    orientation_coherence,
    part_shares,
    recognise_scene,
    vertical_edge_share,
)


def _bands(colours_rgb, height=120, width=160, noise=2.0, seed=0):
    """Horizontal bands of the given RGB colours (equal heights), with a little sensor noise."""
    rng = np.random.default_rng(seed)
    img = np.zeros((height, width, 3), np.float32)
    edges = np.linspace(0, height, len(colours_rgb) + 1).astype(int)
    for (r, g, b), y0, y1 in zip(colours_rgb, edges[:-1], edges[1:], strict=True):
        img[y0:y1] = (b, g, r)
    img += rng.normal(0, noise, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def _share(scene_map, rows, name):
    return float((scene_map[rows] == CLASS_IDS[name]).mean())


def test_sky_green_road_outdoor_layout():
    img = _bands([(135, 206, 235), (34, 139, 34), (110, 110, 112)], height=180, width=240)
    result = recognise_scene(img)
    h = img.shape[0]
    assert result.map.shape == img.shape[:2] and result.map.dtype == np.uint8
    assert _share(result.map, slice(5, h // 3 - 5), "sky") > 0.95
    assert _share(result.map, slice(h // 3 + 5, 2 * h // 3 - 5), "grass") > 0.95
    assert _share(result.map, slice(2 * h // 3 + 5, h), "road") > 0.95
    assert result.setting == "outdoor" and result.setting_confidence > 0.9
    assert result.parts["sky"] == pytest.approx(1 / 3, abs=0.05)
    assert result.parts["road"] == pytest.approx(1 / 3, abs=0.05)


def test_map_is_upsampled_to_any_input_size():
    img = _bands([(135, 206, 235), (34, 139, 34), (110, 110, 112)], height=480, width=854)
    result = recognise_scene(img)
    assert result.map.shape == (480, 854)
    small = recognise_scene(img, full_size_map=False)
    assert small.map.shape[1] == SceneRules().work_width


def test_indoor_ceiling_wall_floor_from_top_to_bottom():
    # white ceiling, warm beige wall, brown wooden floor
    img = _bands([(250, 250, 250), (230, 205, 175), (230, 205, 175), (120, 75, 40)], height=160, width=200)
    result = recognise_scene(img)
    h = img.shape[0]
    assert result.setting == "indoor"
    assert _share(result.map, slice(2, h // 4 - 4), "ceiling") > 0.9
    assert _share(result.map, slice(h // 4 + 4, 3 * h // 4 - 4), "wall") > 0.9
    assert _share(result.map, slice(3 * h // 4 + 4, h - 2), "floor") > 0.9


def test_missing_wall_is_filled_between_ceiling_and_floor():
    h, w = 60, 80
    rows = ((np.arange(h, dtype=np.float32) + 0.5) / h)[:, None] * np.ones((1, w), np.float32)
    texture = np.zeros((h, w), np.float32)
    texture[15:40] = 50.0  # the middle is all texture: no wall found by colour
    out = indoor_layout(texture, rows, SceneRules())
    assert (out[:15] == CLASS_IDS["ceiling"]).all()
    assert (out[15:40] == CLASS_IDS["wall"]).all()
    assert (out[40:] == CLASS_IDS["floor"]).all()


def test_warm_bright_region_at_top_is_not_sky():
    # a pink-white wall above a white bed: bright, smooth, touches the top, but warm-tinted
    img = _bands([(240, 222, 222), (240, 222, 222), (205, 200, 195)], height=120, width=160)
    result = recognise_scene(img)
    assert "sky" not in result.parts
    assert result.setting == "indoor"


def test_setting_hint_overrides():
    img = _bands([(135, 206, 235), (34, 139, 34), (110, 110, 112)])
    result = recognise_scene(img, setting_hint="indoor")
    assert result.setting == "indoor" and result.setting_confidence == 1.0
    assert set(result.parts) <= {"wall", "ceiling", "floor", "other"}


def test_decide_setting_confidence_grows_with_margin():
    s1, c1 = decide_setting(0.16, 0.15)
    s2, c2 = decide_setting(0.8, 0.15)
    s3, _ = decide_setting(0.0, 0.15)
    assert s1 == s2 == "outdoor" and s3 == "indoor"
    assert 0.5 <= c1 < c2 <= 1.0


def test_part_shares_ignore_unlabelled():
    m = np.zeros((10, 10), np.uint8)
    m[:5] = CLASS_IDS["sky"]
    m[5:7] = CLASS_IDS["road"]
    assert part_shares(m) == {"sky": 0.5, "road": 0.2}


def test_summary_is_json_ready():
    import json

    img = _bands([(135, 206, 235), (34, 139, 34), (110, 110, 112)])
    summary = recognise_scene(img).summary()
    assert set(summary) == {"setting", "setting_confidence", "parts"}
    json.dumps(summary)


def test_vertical_edge_share_sees_upright_stripes_not_level_ones():
    stripes = np.zeros((90, 160), np.uint8)
    stripes[:, ::8] = 220  # one-pixel upright lines every 8 px, like book spines
    level = np.zeros((90, 160), np.uint8)
    level[::8] = 220
    assert vertical_edge_share(stripes) > 0.2
    assert vertical_edge_share(level) == 0.0
    assert vertical_edge_share(np.full((90, 160), 128, np.uint8)) == 0.0


def test_many_vertical_edges_tip_a_borderline_scene_indoors():
    # A wall of upright shelves: strong vertical edges and nothing sky-like; the same colours without
    # the edges, and evidence just over the threshold, stay outdoors.
    from motionscope.recognition.scene import outdoor_evidence

    plain = outdoor_evidence(0.0, 0.3, 0.0, 0.0, 0.1)
    shelves = outdoor_evidence(0.0, 0.3, 0.0, 0.0, 0.1, vertical_edges=0.25)
    assert plain > SceneRules().indoor_threshold > shelves
    assert outdoor_evidence(0.0, 0.3, 0.0, 0.0, 0.1, vertical_edges=0.1) == plain  # below the floor


def test_blue_sky_with_some_warm_lit_cloud_stays_sky():
    # Top: blue sky with every third row a faintly warm (sunlit) cloud tint, over 10% of the region;
    # the warm-share test alone would call it a wall, but its mean CIELab b* is clearly blue.
    img = _bands([(120, 170, 235), (120, 170, 235), (34, 139, 34), (110, 110, 112)], height=160, width=160)
    img[0:80:3] = (226, 232, 238)  # BGR: slightly warm white (R > B), saturation just over 10/255
    result = recognise_scene(img)
    assert result.parts.get("sky", 0) > 0.3
    assert result.setting == "outdoor"
    strict = recognise_scene(img, rules=SceneRules(sky_blue_max_b=-100.0))  # exception off
    assert strict.parts.get("sky", 0) < 0.05


def test_orientation_coherence_is_high_on_stripes_low_on_speckle():
    rng = np.random.default_rng(3)
    stripes = np.tile((np.arange(80) % 6 < 3).astype(np.uint8) * 200, (60, 1))
    speckle = rng.integers(0, 255, (60, 80)).astype(np.uint8)
    assert orientation_coherence(stripes)[10:-10, 10:-10].mean() > 0.95
    assert orientation_coherence(speckle)[10:-10, 10:-10].mean() < 0.3


def test_crown_textured_every_way_is_tree_a_facade_is_building():
    h, w = 120, 240
    rng = np.random.default_rng(5)
    img = _bands([(135, 190, 235), (130, 120, 110), (130, 120, 110), (110, 110, 112)], height=h, width=w)
    band = slice(h // 4, 2 * h // 3)
    # Left half: bare branches against the sky (speckle); right half: a facade of upright window edges.
    twigs = rng.integers(60, 230, (2 * h // 3 - h // 4, w // 2))
    img[band, : w // 2] = twigs[:, :, None].astype(np.uint8)
    facade = np.where((np.arange(w // 2) % 8) < 4, 80, 170)[None, :].repeat(2 * h // 3 - h // 4, 0)
    img[band, w // 2 :] = facade[:, :, None].astype(np.uint8)
    result = recognise_scene(img)
    inner = slice(h // 4 + 6, 2 * h // 3 - 6)
    assert (result.map[inner, 30 : w // 2 - 30] == CLASS_IDS["tree"]).mean() > 0.8
    assert (result.map[inner, w // 2 + 30 : w - 30] == CLASS_IDS["building"]).mean() > 0.8
    no_crown = recognise_scene(img, rules=SceneRules(crown_max_coherence=-1.0))
    assert (no_crown.map[inner, 30 : w // 2 - 30] == CLASS_IDS["tree"]).mean() < 0.2


def test_facade_in_shadow_is_still_building():
    h, w = 120, 160
    img = _bands([(135, 190, 235), (150, 140, 130), (150, 140, 130), (110, 110, 112)], height=h, width=w)
    img[h // 4 : h // 2, w // 2 :] = (22, 24, 25)  # the shaded half of the facade (HSV value < 0.16)
    result = recognise_scene(img)
    shade = result.map[h // 4 + 4 : h // 2 - 4, w // 2 + 4 : w - 4]
    assert (shade == CLASS_IDS["building"]).mean() > 0.9
    assert result.setting == "outdoor"


def test_brown_earth_on_the_ground_counts_as_ground_not_against_outdoors():
    # greenery above bare brown earth (dull enough to be ground): the earth is outdoor ground
    img = _bands([(34, 139, 34), (150, 122, 95), (150, 122, 95)], height=120, width=160)
    result = recognise_scene(img)
    assert result.parts.get("road", 0.0) > 0.3
    assert result.setting == "outdoor"
    assert result.outdoor_evidence is not None and result.outdoor_evidence > SceneRules().indoor_threshold


def test_brown_wood_above_the_floor_still_speaks_for_indoors():
    # the same brown as wooden panelling filling the frame above a grey floor: indoor
    img = _bands([(150, 122, 95), (150, 122, 95), (110, 110, 112)], height=120, width=160)
    result = recognise_scene(img)
    assert result.setting == "indoor"


def test_sequence_setting_keeps_the_video_setting_through_one_odd_frame():
    seq = SequenceSetting(threshold=0.15, memory=12)
    decided = [seq.update(e)[0] for e in (0.5, 0.4, 0.6, -0.2, 0.5)]
    assert decided == ["outdoor"] * 5  # the -0.2 frame alone would be indoor
    assert decide_setting(-0.2, 0.15)[0] == "indoor"
    assert seq.mean == pytest.approx(np.mean([0.5, 0.4, 0.6, -0.2, 0.5]))  # plain mean within memory


def test_sequence_setting_follows_a_lasting_change_and_resets():
    seq = SequenceSetting(threshold=0.15, memory=4)
    for _ in range(8):
        seq.update(0.6)
    after = [seq.update(-0.4)[0] for _ in range(8)]  # walked indoors
    assert after[0] == "outdoor" and after[-1] == "indoor"
    seq.reset()
    assert seq.update(-0.4)[0] == "indoor"
    per_frame = SequenceSetting(threshold=0.15, memory=1)
    assert [per_frame.update(e)[0] for e in (0.6, -0.4, 0.6)] == ["outdoor", "indoor", "outdoor"]


def test_bright_warm_paving_filling_the_frame_is_ground_seen_from_above():
    # a drone looking straight down at beige paving: no sky, one dull smooth surface top to bottom
    paving = _bands([(215, 200, 180)], height=120, width=160)
    result = recognise_scene(paving)
    assert result.setting == "outdoor"
    # the same warm surface above a bed, cut from it by an edge, is still a wall (indoors)
    wall = _bands([(215, 200, 180), (215, 200, 180), (150, 150, 150)], height=120, width=160)
    assert recognise_scene(wall).setting == "indoor"


def test_a_panorama_keeps_rows_enough_for_its_layout():
    # 8000x500 at the 160 px working width was 10 rows: the sky's top rows were gone (sky 0).
    import cv2

    from motionscope.recognition.scene import MIN_WORK_HEIGHT

    h, w = 120, 160
    street = np.zeros((h, w, 3), np.uint8)
    street[: h // 3] = (235, 190, 150)  # sky blue (BGR)
    street[h // 3 :] = (110, 110, 110)  # grey road
    wide = cv2.resize(street, (w * 50, h * 4), interpolation=cv2.INTER_NEAREST)
    assert wide.shape[1] * MIN_WORK_HEIGHT / wide.shape[0] > 160  # the working width grows for it
    as_is, panorama = recognise_scene(street), recognise_scene(wide)
    assert as_is.parts["sky"] > 0.2
    assert abs(panorama.parts["sky"] - as_is.parts["sky"]) < 0.05
