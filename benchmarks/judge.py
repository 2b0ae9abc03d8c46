"""How far is a render from its reference, to the eye? ColorVideoVDP's JOD (and FLIP) of two files.

    python -m benchmarks.judge TEST.exr REFERENCE.exr --ppd 60 --luminance-scale 100 [--json]

The judge of every benchmark (:mod:`benchmarks.toolkit.judging`: issue 11's protocol, its display
and references) on two images: the JOD, 10 = no visible difference, and FLIP's mean beside it.
"""

from __future__ import annotations

import json

from benchmarks import toolkit as tk

CLI = tk.Cli(__name__, __doc__, judge=True)
CLI.add_argument("test", help="the render (EXR, PFM, ...)")
CLI.add_argument("reference", help="the reference it is judged against")
CLI.add_argument(
    "--ppd",
    type=float,
    default=60.0,
    help="pixels per degree of the display (default 60: a desktop monitor at arm's length)",
)
CLI.add_argument(
    "--luminance-scale", type=float, default=100.0, help="cd/m^2 per image unit (default 100)"
)
CLI.add_argument("--no-flip", action="store_true", help="the JOD only")
CLI.add_argument("--json", action="store_true", help="the judgement and its protocol as JSON")


def run(args) -> int:
    import metric_core

    try:
        judge = tk.Judge(
            ppd=args.ppd, luminance_scale=args.luminance_scale, with_flip=not args.no_flip
        )
        test, reference = (metric_core.read_image(p) for p in (args.test, args.reference))
        result = judge.judge(test, reference)
    except (ValueError, TypeError, OSError) as exc:
        raise tk.BadInput(exc) from None
    if args.json:
        print(json.dumps(result.as_dict(), indent=2))
    else:
        flip = "" if result.flip_mean is None else f", FLIP {result.flip_mean:.4f}"
        print(
            f"{result.jod:.3f} JOD{flip} ({args.ppd:g} ppd, {args.luminance_scale:g} cd/m^2 "
            "per unit)"
        )
    return 0


main = CLI.entry(run)


if __name__ == "__main__":
    raise SystemExit(main())
