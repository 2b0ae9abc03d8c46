"""``progressive compare``: the perceptual distance between two images, and where it is.

References
----------
[Rushmeier1995] (entries in :mod:`metric_core.references`)
"""

from __future__ import annotations

import json
from pathlib import Path


def add_compare(sub) -> None:
    p = sub.add_parser(
        "compare",
        help="perceptual distance between two images",
        description="Distance between two HDR images under one of the metrics "
        "of Rushmeier et al. (1995). Lower is closer; 0 is identical.",
    )
    p.add_argument("reference", nargs="?", help="reference image (EXR, HDR, PFM, TIFF, PNG, JPEG)")
    p.add_argument("test", nargs="?", help="test image, same size as the reference")
    p.add_argument("--model", default=None, help="metric name (default model3; see --list-models)")
    p.add_argument(
        "--jod",
        action="store_true",
        help="print ColorVideoVDP's JOD instead (our own model, metric_core.jod: 10 = "
        "no visible difference; needs --ppd; the display of docs/jod.md)",
    )
    view = p.add_mutually_exclusive_group()
    view.add_argument(
        "--fov",
        type=float,
        metavar="DEG",
        help="horizontal field of view of the displayed image, degrees (life-size; the paper uses 35)",
    )
    view.add_argument(
        "--ppd", type=float, metavar="N", help="pixels per degree of a display (FLIP uses 67)"
    )
    p.add_argument(
        "--luminance-scale",
        type=float,
        default=None,
        metavar="S",
        help="cd/m^2 per image unit (Model 3 uses absolute luminance; default 1, and "
        "100 with --jod)",
    )
    p.add_argument("--csf", default=None, help="override the model's CSF (see --list-models)")
    p.add_argument(
        "--boundary",
        default=None,
        metavar="NAME",
        help="how the spectral models' FFT treats the frame's edges: periodic (the "
        "paper's, default), mirror or window (see docs/frame-edges.md)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print a JSON object with the score and every parameter used",
    )
    p.add_argument(
        "--map", metavar="OUT.png", help="write a per-region heat map of the visible error"
    )
    p.add_argument(
        "--tile",
        type=int,
        default=16,
        metavar="PX",
        help="region size of --map, pixels (default 16)",
    )
    p.add_argument(
        "--like",
        metavar="OUT.json",
        help="judge as that render did: its unit, model, viewing and luminance "
        "scale, and print the error in the unit of its threshold (the image the JSON "
        "belongs to is the render, the other the reference)",
    )
    p.add_argument(
        "--list-models", action="store_true", help="list the metrics and CSFs, then exit"
    )
    p.set_defaults(func=cmd_compare)


def cmd_compare(args) -> int:
    # Here, not at the top: building the parser (every command) stays free of NumPy and SciPy.
    import numpy as np

    import metric_core as mc

    from ..outputs import strict_json

    if args.list_models:
        for m in mc.MODELS.values():
            print(f"{m.name:10s} {m.description} [{m.input_domain}; reproduces {m.reproduces}]")
        print("\nCSFs (--csf):")
        for c in mc.CSFS.values():
            print(f"{c.name:24s} {c.source}")
        return 0
    if args.reference is None or args.test is None:
        raise ValueError("compare needs two images: progressive compare REF TEST --fov DEG")
    if args.like is not None:
        if args.jod:
            raise ValueError("--like judges in the unit of the render's threshold: drop --jod")
        return _compare_like(args)
    if args.jod:
        return _compare_jod(args)
    args.model = args.model or "model3"
    args.luminance_scale = 1.0 if args.luminance_scale is None else args.luminance_scale
    if args.fov is None and args.ppd is None:
        raise ValueError(
            "give the viewing geometry: --fov DEG (life-size; the paper uses 35) "
            "or --ppd N (a display; FLIP uses 67)"
        )
    args.boundary = args.boundary or "periodic"
    if args.map and Path(args.map).suffix.lower() != ".png":
        raise ValueError(f"--map writes a PNG heat map: {args.map} must end in .png")
    mc.get_model(args.model)  # a bad name fails before the files are read
    mc.get_boundary(args.boundary)
    for path in (args.reference, args.test):
        if Path(path).is_dir():
            raise IsADirectoryError(f"{path} is a folder: give an image file")
    ref = mc.read_image(args.reference)
    test = mc.read_image(args.test)
    ref = mc.metrics.as_float_image(ref, name=f"reference {args.reference}")
    test = mc.metrics.as_float_image(test, name=f"test {args.test}")
    mc.metrics.check_same_shape(ref, test)
    if args.map and args.tile > max(ref.shape[:2]):
        raise ValueError(
            f"--tile {args.tile} is larger than the image ({ref.shape[1]} x "
            f"{ref.shape[0]} pixels): use at most {max(ref.shape[:2])}"
        )
    kwargs = dict(
        model=args.model,
        fov_deg=args.fov,
        ppd=args.ppd,
        luminance_scale=args.luminance_scale,
        csf=args.csf,
        boundary=args.boundary,
    )
    a = mc.prepare(ref, name="reference", **kwargs)
    b = mc.prepare(test, name="test", **kwargs)
    score = mc.compare(a, b)
    if args.map:
        if a.energy > 0 and mc.get_model(a.model).spectral:
            # Each region's visible error relative to the reference's visible signal: the unit
            # of the render threshold.
            regions = mc.relative_tile_error(a, b, tile_px=args.tile)
        else:
            regions = np.sqrt(mc.pool_tiles(mc.error_map_prepared(a, b), tile_px=args.tile))
        mc.write_map_png(args.map, regions, vmin=0.0, scale_px=args.tile)
    if args.json:
        options = dict(a.options)
        print(
            json.dumps(
                strict_json(
                    {
                        "score": score,
                        "model": a.model,
                        "reference": args.reference,
                        "test": args.test,
                        "height_px": a.shape[0],
                        "width_px": a.shape[1],
                        **a.geometry.as_dict(),
                        "luminance_scale": args.luminance_scale,
                        **options,
                        "map": args.map,
                        "tile_px": args.tile if args.map else None,
                    }
                ),
                indent=2,
                allow_nan=False,
            )
        )
    else:
        print(f"{score:.6g}")
    return 0


def _compare_jod(args) -> int:
    """``--jod``: the JOD of the test against the reference (metric_core.cvvdp)."""
    import metric_core as mc

    from ..outputs import strict_json

    for name in ("model", "csf", "boundary", "fov"):
        if getattr(args, name) is not None:
            raise ValueError(
                f"--jod is ColorVideoVDP's model at a display: drop --"
                f"{name.replace('_', '-')} (give --ppd)"
            )
    if args.ppd is None:
        raise ValueError(
            "--jod needs the display's pixels per degree: --ppd N (60 is a desktop "
            "monitor at arm's length)"
        )
    if args.map and Path(args.map).suffix.lower() != ".png":
        raise ValueError(f"--map writes a PNG heat map: {args.map} must end in .png")
    scale = 100.0 if args.luminance_scale is None else args.luminance_scale
    model = mc.JodModel(ppd=args.ppd, luminance_scale=scale)  # bad numbers fail before reading
    for path in (args.reference, args.test):
        if Path(path).is_dir():
            raise IsADirectoryError(f"{path} is a folder: give an image file")
    ref = mc.read_image(args.reference)
    test = mc.read_image(args.test)
    if args.map and args.tile > max(ref.shape[:2]):
        raise ValueError(
            f"--tile {args.tile} is larger than the image ({ref.shape[1]} x "
            f"{ref.shape[0]} pixels): use at most {max(ref.shape[:2])}"
        )
    result = model.score(model.prepare(ref), test, difference_map=bool(args.map))
    if args.map:
        # Each region's mean JOD deficit (10 - JOD per pixel, 0 = invisible).
        mc.write_map_png(
            args.map,
            mc.pool_tiles(result.difference_map, tile_px=args.tile),
            vmin=0.0,
            scale_px=args.tile,
        )
    if args.json:
        print(
            json.dumps(
                strict_json(
                    {
                        **result.as_dict(),
                        "reference": args.reference,
                        "test": args.test,
                        "map": args.map,
                        "tile_px": args.tile if args.map else None,
                    }
                ),
                indent=2,
                allow_nan=False,
            )
        )
    else:
        print(f"{result.jod:.6g}")
    return 0


def _compare_like(args) -> int:
    """``--like OUT.json``: the error in the unit of the render's threshold, with its settings."""
    import metric_core as mc

    from .. import api
    from ..outputs import strict_json
    from ..settings import Settings

    like = Path(args.like)
    if like.is_dir():
        raise IsADirectoryError(f"--like {like} is a folder: give a render's OUT.json")
    try:
        data = json.loads(like.read_text(encoding="utf-8"))
        settings = Settings(**data["settings"])
    except FileNotFoundError:
        raise FileNotFoundError(f"--like file not found: {like}") from None
    except (ValueError, KeyError, TypeError) as exc:
        raise ValueError(
            f"--like {like} is not a render's JSON sidecar ({type(exc).__name__}: {exc})"
        ) from None
    for name in ("model", "fov", "ppd", "luminance_scale", "csf", "boundary", "map"):
        if getattr(args, name) is not None:
            flag = name.replace("_", "-")
            raise ValueError(f"--like takes the model and viewing from {like}: drop --{flag}")
    image_path, ref_path = _render_and_reference(like, data, Path(args.reference), Path(args.test))
    for path in (image_path, ref_path):
        if path.is_dir():
            raise IsADirectoryError(f"{path} is a folder: give an image file")
    image = mc.read_image(image_path)
    reference = mc.read_image(ref_path)
    # As the render's own estimator does, filter undershoot reads as black.
    error = api.measure_error(image, reference, settings=settings, clip_negative=True)
    if args.json:
        from ..units import get_unit

        unit = get_unit(settings.unit)
        print(
            json.dumps(
                strict_json(
                    {
                        "error": error,
                        "unit": unit.name,
                        "unit_label": unit.label,
                        "threshold": settings.threshold,
                        "below_threshold": bool(unit.meets(error, settings.threshold)),
                        "image": str(image_path),
                        "reference": str(ref_path),
                        "like": str(like),
                        "settings": settings.as_dict(),
                    }
                ),
                indent=2,
                allow_nan=False,
            )
        )
    else:
        print(f"{error:.6g}")
    return 0


def _render_and_reference(like: Path, data: dict, first: Path, second: Path) -> tuple:
    """(the render, the reference): the render is the image the sidecar belongs to.

    A sidecar belongs to ``OUT.exr`` beside it (``OUT.json``) and to the output it names; a
    sidecar that belongs to neither image would judge them with another render's settings, so
    it is refused.
    """
    own = {like.with_suffix(".exr").resolve()}
    if data.get("output"):
        own.add(Path(str(data["output"])).resolve())
    if first.resolve() in own:
        return first, second
    if second.resolve() in own:
        return second, first
    owner = data.get("output") or like.with_suffix(".exr")
    raise ValueError(
        f"--like {like} is the sidecar of {owner}, neither {first} nor {second}: "
        f"give the JSON written beside the render (OUT.json for OUT.exr)"
    )
