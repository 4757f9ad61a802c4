"""Fuzz every reader of user-supplied files and options with Hypothesis.

The contract: malformed input raises a :class:`~motionscope.errors.MotionscopeError` (InputError or
OptionError, which the command line prints as one line), never another exception, and never hangs.
Each reader is fed (a) arbitrary bytes / text, (b) arbitrary JSON, and (c) mutations of a valid
document (a value replaced by any JSON value, or a key or item deleted), which reach deep validation
code that random JSON rarely gets past.

Every crash the fuzzing found is fixed and kept as a regression case in ``HOSTILE_INPUTS``.
"""

from __future__ import annotations

import copy
import functools
import importlib
import json
import math
import signal
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motionscope.errors import MotionscopeError
from motionscope.results import CameraMotion, Detection, FrameResult

FUZZ = settings(deadline=2000, max_examples=200, suppress_health_check=[HealthCheck.too_slow])
#: A reader taking longer than this on one small input is taken to hang.
HANG_S = 5


class ReaderHung(BaseException):
    """Raised by the alarm; a BaseException so no reader's ``except Exception`` can swallow it."""


def _on_alarm(signum, frame):
    raise ReaderHung(f"reader did not return within {HANG_S} s")


def call_reader(fn: Callable[..., Any], *args: Any) -> None:
    """Call ``fn``; a MotionscopeError is fine, any other exception (or a hang) fails the test."""
    alarm = hasattr(signal, "SIGALRM")  # POSIX only; elsewhere a hang is left to Hypothesis's deadline
    previous = signal.signal(signal.SIGALRM, _on_alarm) if alarm else None
    if alarm:
        signal.alarm(HANG_S)
    try:
        fn(*args)
    except MotionscopeError:
        pass
    finally:
        if alarm:
            signal.alarm(0)
            signal.signal(signal.SIGALRM, previous)


def _optional(module: str):
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        pytest.skip(f"{module} is not importable (written by another module's owner?): {exc}")


# ----------------------------------------------------------------------------------------- strategies

#: Values that often break number handling: non-finite floats, int64 edges, empty and odd strings.
edge_values = st.sampled_from(
    [math.inf, -math.inf, math.nan, 2**63, -(2**63) - 1, -1, 0, 1e308, "", "0", "nan"]
)
json_scalars = (
    edge_values
    | st.none()
    | st.booleans()
    | st.integers(min_value=-(2**70), max_value=2**70)
    | st.floats()  # NaN and +-inf included: json.dumps writes them, json.loads reads them back
    | st.text(max_size=12)
)
json_values = st.recursive(
    json_scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=16,
)


def _paths(node: Any, prefix: tuple = ()) -> Iterator[tuple]:
    """Every path (tuple of keys / indices) below ``node``."""
    children = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, child in children:
        yield (*prefix, key)
        yield from _paths(child, (*prefix, key))


@st.composite
def mutations_of(draw: st.DrawFn, valid: Any) -> Any:
    """``valid`` with 1-3 random edits: a value replaced by any JSON value, or a key / item deleted."""
    doc = copy.deepcopy(valid)
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(doc))
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        if draw(st.booleans()):
            parent[path[-1]] = draw(json_values)
        else:
            del parent[path[-1]]
    return doc


def to_json_text(doc: Any) -> str:
    return json.dumps(doc)  # allow_nan: NaN / Infinity literals are part of what users may feed us


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> Path:
    """One scratch file reused by every example (function-scoped tmp_path cannot be used with @given)."""
    return tmp_path_factory.mktemp("fuzz") / "input"


def _write(path: Path, content: bytes | str) -> Path:
    if isinstance(content, str):
        content = content.encode("utf-8", "surrogatepass")
    path.write_bytes(content)
    return path


# ------------------------------------------------------------------------------------ results JSONL

VALID_RESULT = FrameResult(
    frame_index=3,
    frame_name="00003",
    width=640,
    height=360,
    camera=CameraMotion(
        shift=2.0, angle=90.0, direction="down", model="homography", inliers=10, reliable=True
    ),
    detections=[
        Detection((1, 2, 30, 40), 0.5, "person", {"person": 0.9}, (1.0, 2.0), 7, 1, "tall"),
        Detection((5, 5, 9, 9), 0.1),
    ],
    scene={"setting": "outdoor"},
    timings_ms={"total": 3.0},
).to_dict()


@FUZZ
@given(st.text(max_size=300))
def test_frame_result_from_any_text(text):
    call_reader(FrameResult.from_json, text)


@FUZZ
@given(json_values)
def test_frame_result_from_any_json(doc):
    call_reader(FrameResult.from_json, to_json_text(doc))


@FUZZ
@given(mutations_of(VALID_RESULT))
def test_frame_result_from_mutated_result(doc):
    call_reader(FrameResult.from_json, to_json_text(doc))


@FUZZ
@given(st.lists(st.one_of(st.binary(max_size=80), mutations_of(VALID_RESULT).map(to_json_text)), max_size=4))
def test_read_jsonl_from_mixed_lines(scratch, lines):
    from motionscope.results import read_jsonl

    parts = [p if isinstance(p, bytes) else p.encode() for p in lines]
    call_reader(read_jsonl, _write(scratch, b"\n".join(parts)))


# ------------------------------------------------------------------------------------ ground truth


@FUZZ
@given(
    st.text(alphabet=st.sampled_from("0123456789.,; \t-+eEnaNifINF_x"), max_size=60) | st.text(max_size=40)
)
def test_box_line_from_any_text(line):
    groundtruth = _optional("motionscope.evaluate.groundtruth")
    call_reader(groundtruth.parse_box_line, line, "fuzz:1")


@FUZZ
@given(st.binary(max_size=300) | st.text(max_size=300).map(lambda t: t.encode("utf-8", "surrogatepass")))
def test_box_file_from_any_bytes(scratch, content):
    groundtruth = _optional("motionscope.evaluate.groundtruth")
    call_reader(groundtruth.read_box_file, _write(scratch, content))


VALID_LABELS = {
    "bear": {"label": "animal", "accept": ["animal", "other"], "setting": "outdoor"},
    "car-turn": "vehicle",
    "walk": {"accept": ["person"]},
}


@FUZZ
@given(json_values | mutations_of(VALID_LABELS))
def test_labels_json_from_any_document(scratch, doc):
    groundtruth = _optional("motionscope.evaluate.groundtruth")
    call_reader(groundtruth.load_labels, _write(scratch, to_json_text(doc)))


@FUZZ
@given(st.binary(max_size=200))
def test_labels_json_from_any_bytes(scratch, content):
    groundtruth = _optional("motionscope.evaluate.groundtruth")
    call_reader(groundtruth.load_labels, _write(scratch, content))


# ------------------------------------------------------------------------ colour thresholds, cases


@functools.cache
def _packaged(name: str) -> Any:
    """A packaged data file, read once: Hypothesis needs the same seed document for every example."""
    from importlib import resources

    return json.loads(resources.files("motionscope").joinpath(f"data/{name}").read_text(encoding="utf-8"))


@FUZZ
@given(st.data())
def test_colour_thresholds_from_any_document(scratch, data):
    colour = _optional("motionscope.recognition.colour")
    doc = data.draw(json_values | mutations_of(_packaged("colour_thresholds.json")))
    call_reader(colour.load_colour_thresholds, _write(scratch, to_json_text(doc)))


@FUZZ
@given(st.data())
def test_case_base_from_any_document(scratch, data):
    cases = _optional("motionscope.recognition.cases")
    doc = data.draw(json_values | mutations_of(_packaged("case_base.json")))
    call_reader(cases.load_case_base, _write(scratch, to_json_text(doc)))


@FUZZ
@given(st.binary(max_size=200))
def test_colour_and_case_files_from_any_bytes(scratch, content):
    colour = _optional("motionscope.recognition.colour")
    cases = _optional("motionscope.recognition.cases")
    call_reader(colour.load_colour_thresholds, _write(scratch, content))
    call_reader(cases.load_case_base, _write(scratch, content))


# ------------------------------------------------------------------------------- --set overrides


@dataclass
class _AllKinds:
    """Settings of every field type a profile uses, for apply_overrides."""

    flag: bool = False
    count: int = 3
    ratio: float = 0.5
    method: str = "surf"
    optional: str | None = None
    size: tuple[int, int] = (1, 2)


override_items = st.lists(
    st.text(max_size=20)
    | st.builds(
        lambda k, v: f"{k}={v}",
        st.sampled_from(["flag", "count", "ratio", "method", "optional", "size", "x", " "]),
        st.text(max_size=12),
    ),
    max_size=5,
)


@FUZZ
@given(override_items)
def test_set_overrides_parse_and_apply(items):
    from motionscope.cli.common import parse_overrides
    from motionscope.profiles._overrides import apply_overrides

    def parse_and_apply():
        apply_overrides(_AllKinds(), parse_overrides(items))

    call_reader(parse_and_apply)


#: Profile -> (module, class) of its settings dataclass: the keys ``--set`` accepts.
PROFILE_SETTINGS = {
    "default": ("motionscope.motion.detector", "DefaultSettings"),
    "thesis": ("motionscope.thesis.detector", "ThesisSettings"),
}


def _setting_names(profile: str) -> list[str]:
    from motionscope.profiles._overrides import setting_fields

    module, cls = PROFILE_SETTINGS[profile]
    return [f.name for f in setting_fields(getattr(_optional(module), cls))]


@pytest.mark.parametrize("profile", sorted(PROFILE_SETTINGS))
@settings(FUZZ, max_examples=100)
@given(data=st.data())
def test_set_overrides_reach_the_profiles(profile, data):
    from motionscope.profiles import build_detector

    keys = _setting_names(profile)
    values = st.text(max_size=10) | st.sampled_from(
        ["0", "-1", "1e9", "nan", "inf", "-inf", "true", "surf", "full", "", "99999999999999999999"]
    )
    overrides = data.draw(st.dictionaries(st.sampled_from(keys), values, max_size=3))
    call_reader(build_detector, profile, overrides)


# ------------------------------------------------------------------------ known hostile inputs

# json.loads raises more than JSONDecodeError for these two; every loader must turn them into InputError:
_BIG_INT = "1" * 5000  # past Python's 4300-digit int-from-text limit: a plain ValueError
_DEEP = "[" * 100_000  # RecursionError
_RESULT_INF_INDEX = '{"frame_index":1e999,"frame_name":"a","width":1,"height":1}'
_RESULT_INF_POINTS = (
    '{"frame_index":0,"frame_name":"a","width":1,"height":1,"detections":[{"box":[0,0,1,1],"points":1e999}]}'
)


def _reader(name: str) -> Callable[[Path], Any]:
    module, func = name.rsplit(".", 1)
    return getattr(_optional(module), func)


def _case(reader: str, name: str, content: str):
    """One hostile input for ``reader`` (dotted path)."""
    return pytest.param(reader, content, id=f"{reader.rsplit('.', 1)[1]}-{name}")


_RESULTS = "motionscope.results.read_jsonl"
_LABELS = "motionscope.evaluate.groundtruth.load_labels"
_COLOURS = "motionscope.recognition.colour.load_colour_thresholds"
_CASES = "motionscope.recognition.cases.load_case_base"

HOSTILE_INPUTS = [
    _case(_RESULTS, "big-int", _BIG_INT),
    _case(_RESULTS, "deep", _DEEP),
    _case(_RESULTS, "inf-frame-index", _RESULT_INF_INDEX),
    _case(_RESULTS, "inf-points", _RESULT_INF_POINTS),
    _case(_LABELS, "big-int", _BIG_INT),
    _case(_LABELS, "deep", _DEEP),
    _case(_LABELS, "accept-null", '{"walk": {"accept": null}}'),
    _case("motionscope.evaluate.groundtruth.read_box_file", "big-int", _BIG_INT),
    _case(_COLOURS, "big-int", _BIG_INT),
    _case(_COLOURS, "deep", _DEEP),
    _case(_CASES, "big-int", _BIG_INT),
    _case(_CASES, "deep", _DEEP),
]


@pytest.mark.parametrize("reader, content", HOSTILE_INPUTS)
def test_hostile_inputs_give_user_errors(tmp_path, reader, content):
    path = _write(tmp_path / "hostile", content)
    fn = _reader(reader)
    with pytest.raises(MotionscopeError):
        fn(path)
