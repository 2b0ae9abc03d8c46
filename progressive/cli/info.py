"""``progressive info OUT.exr``: what a render was, from its EXR header and its JSON sidecar.

The header's ``progressive:*`` attributes (:mod:`progressive.provenance`) travel with the image;
``OUT.json`` beside it, when present, adds what only it holds (the notes, the files written)
and is checked against the header.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def add_info(sub) -> None:
    p = sub.add_parser(
        "info",
        help="what a render was: spp, stop, estimate, target, versions",
        description="Print how an EXR written by progressive render was made, "
        "from its header attributes (they travel with the file), and from its "
        "JSON sidecar when it lies beside it.",
    )
    p.add_argument("image", metavar="OUT.exr", help="an EXR written by progressive render")
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object: the header's facts, and the sidecar's",
    )
    p.set_defaults(func=cmd_info)


def _read_sidecar(path: Path) -> dict | None:
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(
            f"sidecar {path} is not readable JSON ({exc}); move it away to read the header alone"
        ) from None
    if not isinstance(data, dict):
        raise ValueError(f"sidecar {path} holds no render (a JSON object is expected)")
    return data


def _disagreement(header: dict, sidecar: dict) -> str:
    """Which of spp, stop reason and seed differ between the header and the sidecar."""
    keys = [
        k
        for k in ("spp", "stop_reason", "seed")
        if k in header and k in sidecar and str(header[k]) != str(sidecar[k])
    ]
    return ", ".join(f"{k} {header[k]} here, {sidecar[k]} there" for k in keys)


def cmd_info(args) -> int:
    from .. import provenance

    path = Path(args.image)
    if path.is_dir():
        raise IsADirectoryError(f"{path} is a folder: give an EXR written by progressive render")
    if not path.is_file():
        raise FileNotFoundError(f"image file not found: {path}")
    header = provenance.read(path)
    side_path = provenance.sidecar_path(path)
    sidecar = _read_sidecar(side_path)
    if not header and sidecar is None:
        raise ValueError(
            f"{path} holds no render facts (no {provenance.PREFIX}* header "
            f"attributes) and has no sidecar {side_path.name}: it was not written "
            "by progressive render"
        )
    facts = header or provenance.from_sidecar(sidecar)
    if args.json:
        print(
            json.dumps(
                {
                    "image": str(path),
                    "header": header,
                    "sidecar": str(side_path) if sidecar is not None else None,
                    "sidecar_data": sidecar,
                },
                indent=2,
                default=str,
            )
        )
        return 0
    print(f"{path}" + ("" if header else " (no header attributes: from its sidecar)"))
    lines = provenance.describe(facts)
    width = max(len(label) for label, _ in lines) if lines else 0
    for label, text in lines:
        print(f"  {label:<{width}}  {text}")
    if sidecar is not None:
        differs = _disagreement(header, sidecar) if header else ""
        note = f" (another render: {differs})" if differs else ""
        print(f"  {'sidecar':<{width}}  {side_path}{note}")
        for note_text in sidecar.get("notes") or []:
            print(f"  {'note':<{width}}  {note_text}")
        files = sidecar.get("files") or {}
        for kind, file in files.items():
            print(f"  {kind + ' file':<{width}}  {file}")
    sys.stdout.flush()
    return 0
