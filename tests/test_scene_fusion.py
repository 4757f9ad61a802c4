"""The combination of the ADE20K scene model with the colour rules' texture (learned.textured_sky_to_tree)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import cv2
import numpy as np
import pytest

from motionscope.recognition.learned import SceneFusion, part_probability, textured_sky_to_tree
from motionscope.recognition.scene import CLASS_IDS, recognise_scene

SKY, TREE, ROAD = CLASS_IDS["sky"], CLASS_IDS["tree"], CLASS_IDS["road"]


def _scene():
    """Model map: sky in the top half, road below; texture and tree probability set per test."""
    part_map = np.full((40, 60), SKY, np.uint8)
    part_map[20:] = ROAD
    texture = np.zeros((40, 60), np.float32)
    tree = np.zeros((40, 60), np.float32)
    return part_map, texture, tree


def test_textured_sky_where_the_model_sees_some_tree_becomes_tree():
    part_map, texture, tree = _scene()
    texture[5:15, 10:30] = 30.0  # leaf edges against the sky
    tree[5:15, 10:30] = 0.3  # the model's runner-up is tree
    out = textured_sky_to_tree(part_map, texture, tree)
    assert (out[5:15, 10:30] == TREE).all()
    assert (out[:5] == SKY).all() and (out[15:20] == SKY).all()  # the rest of the sky is left
    assert (part_map[5:15, 10:30] == SKY).all()  # the input is not changed


def test_smooth_sky_and_a_confident_model_answer_are_kept():
    part_map, texture, tree = _scene()
    tree[:, :] = 0.4
    texture[:, 30:] = 30.0
    tree[:, 45:] = 0.01  # textured, but the model gives tree (almost) nothing: trust it
    out = textured_sky_to_tree(part_map, texture, tree)
    assert (out[:20, :30] == SKY).all()  # smooth sky stays sky whatever the tree probability
    assert (out[:20, 45:] == SKY).all()
    assert (out[:20, 30:45] == TREE).all()
    assert (out[20:] == ROAD).all()  # only sky is ever changed


def test_limits_and_a_texture_map_at_working_size():
    part_map, _, tree = _scene()
    tree[:] = 0.3
    texture = np.full((20, 30), 10.0, np.float32)  # half size, as the colour rules measure it
    texture[:, 15:] = 20.0
    out = textured_sky_to_tree(part_map, texture, tree)
    assert (out[:20, :28] == SKY).all() and (out[:20, 32:] == TREE).all()
    lower = textured_sky_to_tree(part_map, texture, tree, SceneFusion(sky_tree_texture=5.0))
    assert (lower[:20] == TREE).all()


def test_part_probability_sums_the_softmax_of_the_mapped_classes():
    rng = np.random.default_rng(0)
    grid = rng.normal(size=(9, 13, 5)).astype(np.float32)
    # The model's output is its grid scaled up 4x with aligned corners: every 4th pixel is a grid value.
    logits = np.zeros((33, 49, 5), np.float32)
    logits[::4, ::4] = grid
    lut = np.array([0, TREE, SKY, TREE, ROAD], np.uint8)
    prob = part_probability(logits, lut, TREE, (18, 26))
    e = np.exp(grid - grid.max(-1, keepdims=True))
    expected = (e[..., 1] + e[..., 3]) / e.sum(-1)
    assert prob.shape == (18, 26)
    assert prob.min() >= expected.min() - 1e-5 and prob.max() <= expected.max() + 1e-5
    coarse = cv2.resize(prob, (13, 9), interpolation=cv2.INTER_AREA)
    assert np.corrcoef(coarse.ravel(), expected.ravel())[0, 1] > 0.9


def test_colour_rules_expose_their_texture_at_working_size():
    img = np.full((120, 320, 3), (200, 170, 120), np.uint8)
    img[60:] = np.random.default_rng(1).integers(0, 255, (60, 320, 3), dtype=np.uint8)
    result = recognise_scene(img)
    assert result.texture is not None and result.texture.shape == result.work_map.shape == (60, 160)
    assert result.texture[40:].mean() > 5 * result.texture[:20].mean()


def _root(name: str) -> Path:
    return Path(__file__).resolve().parents[2] / "shared" / name


def test_model_alone_and_combined_maps_differ_only_by_sky_turned_tree():
    models = _root("models")
    image = _root("data") / "scene-parts" / "images" / "camvid_0001TP_006690.jpg"
    if importlib.util.find_spec("ai_edge_litert") is None:
        pytest.skip("ai-edge-litert is not installed (optional extra scene-model)")
    if not (models / "deeplabv3-mnv2-ade20k").is_dir() or not image.is_file():
        pytest.skip("ADE20K model folder or scene-parts data not found")
    from motionscope.recognition.learned import load_scene_parser

    bgr = cv2.imread(str(image))
    alone, setting_a, _ = load_scene_parser(models, model_alone=True).parse(bgr)
    combined, setting_c, _ = load_scene_parser(models).parse(bgr)
    changed = alone != combined
    assert setting_a == setting_c
    assert changed.any()  # this street has trees against the sky
    assert (alone[changed] == SKY).all() and (combined[changed] == TREE).all()
