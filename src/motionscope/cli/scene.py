"""``motionscope scene INPUT --out DIR [--legend] [--models DIR]``: scene recognition on still images.

Runs scene recognition alone (thesis 3.8-3.9.1) on every image of INPUT (a folder, sorted by name, or
one image file) and writes ``DIR/scene/<name>.png`` (uint8 class ids, image size), ``DIR/scene.jsonl``
(one record per image: name, setting, setting_confidence, parts) and, with ``--legend``, colour
previews in ``DIR/legend/<name>.png``. With ``--models`` the ADE20K scene model is used (it needs the
optional ``ai-edge-litert`` package).
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2

from ..errors import InputError, OptionError, OutputError

IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp")


def register(sub) -> None:
    p = sub.add_parser(
        "scene",
        help="label scene parts (sky, road, wall, ...) and indoor/outdoor on images",
        description="Scene parts and setting for every image of a folder (or one image).",
    )
    p.add_argument("input", metavar="INPUT", help="folder of images (sorted by name) or one image file")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--legend", action="store_true", help="also write colour previews to DIR/legend/")
    p.add_argument(
        "--models", metavar="DIR", help="models folder: use the ADE20K scene model (needs ai-edge-litert)"
    )
    p.add_argument("--width", type=int, default=160, help="working width of the colour rules (default 160)")
    p.set_defaults(func=run)


def list_images(path: Path) -> list[Path]:
    """Image files of a folder sorted by name, or the single image ``path``; InputError when none."""
    if path.is_file():
        if path.suffix.lower() not in IMAGE_SUFFIXES:
            raise InputError(f"{path}: not an image file ({', '.join(IMAGE_SUFFIXES)})")
        return [path]
    if not path.is_dir():
        raise InputError(f"{path}: no such file or folder")
    images = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not images:
        raise InputError(f"{path}: no images found ({', '.join(IMAGE_SUFFIXES)})")
    return images


def run(args) -> int:
    from ..outputs.recognition_figures import render_scene_legend
    from ..stages.learned import load_scene_parser
    from ..stages.scene import SceneRules, part_shares, recognise_scene

    if args.width < 16:
        raise OptionError("--width must be at least 16")
    images = list_images(Path(args.input))
    parser = load_scene_parser(args.models) if args.models else None
    out = Path(args.out)
    try:
        (out / "scene").mkdir(parents=True, exist_ok=True)
        if args.legend:
            (out / "legend").mkdir(parents=True, exist_ok=True)
        jsonl = open(out / "scene.jsonl", "w", encoding="utf-8")
    except OSError as exc:
        raise OutputError(f"cannot write to {out}: {exc.strerror or exc}") from None
    rules = SceneRules(work_width=args.width)
    with jsonl:
        for path in images:
            bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if bgr is None:
                raise InputError(f"{path}: cannot decode image")
            if parser is not None:
                scene_map, setting, confidence = parser.parse(bgr)
                parts = part_shares(scene_map)
            else:
                result = recognise_scene(bgr, rules=rules)
                scene_map, setting, confidence, parts = (
                    result.map,
                    result.setting,
                    result.setting_confidence,
                    result.parts,
                )
            name = path.stem
            if not cv2.imwrite(str(out / "scene" / f"{name}.png"), scene_map):
                raise OutputError(f"cannot write {out / 'scene' / (name + '.png')}")
            if args.legend and not cv2.imwrite(
                str(out / "legend" / f"{name}.png"), render_scene_legend(bgr, scene_map, setting, confidence)
            ):
                raise OutputError(f"cannot write {out / 'legend' / (name + '.png')}")
            record = {
                "name": name,
                "setting": setting,
                "setting_confidence": round(float(confidence), 3),
                "parts": {k: round(float(v), 4) for k, v in parts.items()},
            }
            jsonl.write(json.dumps(record) + "\n")
    print(f"scene: {len(images)} image(s) -> {out}")
    return 0
