"""The ``progressive`` command: ``compare`` two images, ``render`` a scene until it looks done.

Only this module prints and exits; the library raises. Bad input becomes one line on stderr and
exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

#: Exceptions that mean "the input is wrong", reported in one line.
USER_ERRORS = (ValueError, TypeError, FileNotFoundError, PermissionError, IsADirectoryError,
               NotADirectoryError, KeyError)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, not argparse's usage block
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see --help)\n")


def _fail(prog: str, exc: BaseException) -> int:
    message = str(exc).strip().splitlines()
    text = message[0] if message else type(exc).__name__
    if isinstance(exc, KeyError):
        text = text.strip("'\"")
    print(f"{prog}: error: {text}", file=sys.stderr)
    return EXIT_BAD_INPUT


# --- compare -------------------------------------------------------------------------------------


def _add_compare(sub) -> None:
    p = sub.add_parser("compare", help="perceptual distance between two images",
                       description="Distance between two HDR images under one of the metrics "
                       "of Rushmeier et al. (1995). Lower is closer; 0 is identical.")
    p.add_argument("reference", nargs="?", help="reference image (EXR, HDR, PFM, TIFF, PNG, JPEG)")
    p.add_argument("test", nargs="?", help="test image, same size as the reference")
    p.add_argument("--model", default="model3", help="metric name (default model3; see --list-models)")
    view = p.add_mutually_exclusive_group()
    view.add_argument("--fov", type=float, metavar="DEG",
                      help="horizontal field of view of the displayed image, degrees (life-size; the paper uses 35)")
    view.add_argument("--ppd", type=float, metavar="N", help="pixels per degree of a display (FLIP uses 67)")
    p.add_argument("--luminance-scale", type=float, default=1.0, metavar="S",
                   help="cd/m^2 per image unit (Model 3 uses absolute luminance; default 1)")
    p.add_argument("--csf", default=None, help="override the model's CSF (see --list-models)")
    p.add_argument("--json", action="store_true", help="print a JSON object with the score and every parameter used")
    p.add_argument("--map", metavar="OUT.png", help="write a per-region heat map of the visible error")
    p.add_argument("--tile", type=int, default=16, metavar="PX", help="region size of --map, pixels (default 16)")
    p.add_argument("--list-models", action="store_true", help="list the metrics and CSFs, then exit")
    p.set_defaults(func=_cmd_compare)


def _cmd_compare(args) -> int:
    import numpy as np

    import metric_core as mc

    if args.list_models:
        for m in mc.MODELS.values():
            print(f"{m.name:10s} {m.description} [{m.input_domain}; reproduces {m.reproduces}]")
        print("\nCSFs (--csf):")
        for c in mc.CSFS.values():
            print(f"{c.name:24s} {c.source}")
        return 0
    if args.reference is None or args.test is None:
        raise ValueError("compare needs two images: progressive compare REF TEST --fov DEG")
    if args.fov is None and args.ppd is None:
        raise ValueError("give the viewing geometry: --fov DEG (life-size; the paper uses 35) "
                         "or --ppd N (a display; FLIP uses 67)")
    mc.get_model(args.model)  # a bad name fails before the files are read
    ref = mc.read_image(args.reference)
    test = mc.read_image(args.test)
    ref = mc.metrics.as_float_image(ref, name=f"reference {args.reference}")
    test = mc.metrics.as_float_image(test, name=f"test {args.test}")
    mc.metrics.check_same_shape(ref, test)
    kwargs = dict(model=args.model, fov_deg=args.fov, ppd=args.ppd,
                  luminance_scale=args.luminance_scale, csf=args.csf)
    a = mc.prepare(ref, name="reference", **kwargs)
    b = mc.prepare(test, name="test", **kwargs)
    score = mc.compare(a, b)
    if args.map:
        if a.energy > 0 and a.model != "model2":
            # Each region's visible error relative to the reference's visible signal: the unit
            # of the render threshold.
            regions = mc.relative_tile_error(a, b, tile_px=args.tile)
        else:
            regions = np.sqrt(mc.pool_tiles(mc.error_map_prepared(a, b), tile_px=args.tile))
        mc.write_map_png(args.map, regions, vmin=0.0, scale_px=args.tile)
    if args.json:
        options = dict(a.options)
        print(json.dumps({
            "score": score, "model": a.model, "reference": args.reference, "test": args.test,
            "height_px": a.shape[0], "width_px": a.shape[1], **a.geometry.as_dict(),
            "luminance_scale": args.luminance_scale, **options,
            "map": args.map, "tile_px": args.tile if args.map else None,
        }, indent=2))
    else:
        print(f"{score:.6g}")
    return 0


# --- entry point ---------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="progressive",
                     description="Perceptual progressive rendering on Mitsuba 3 (Rushmeier et al. 1995).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    _add_compare(sub)
    from . import cli_batch, cli_render

    cli_render.add_render(sub)
    cli_batch.add_batch(sub)  # imports Dask only when a batch runs
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_BAD_INPUT
    prog = f"progressive {args.command}"
    try:
        return args.func(args)
    except USER_ERRORS as exc:
        return _fail(prog, exc)
    except OSError as exc:
        return _fail(prog, exc)


if __name__ == "__main__":
    sys.exit(main())
