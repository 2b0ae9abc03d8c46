"""``progressive batch``: many renders on Dask, locally or on a cluster given by its address.

Exit codes: 0 when every job is done or skipped, 1 when some failed (after their retries; the
others still ran), 2 for bad input (a bad job file, scene list, flag or scheduler address) in one
line on stderr, 130 after Ctrl-C (or SIGTERM).
"""

from __future__ import annotations

import sys

from .. import interrupts
from ..errors import ClusterStartFailed, one_line
from ._common import EXIT_INTERRUPTED, command_guard, fail

EXIT_JOBS_FAILED = 1


def add_batch(sub) -> None:
    p = sub.add_parser(
        "batch",
        help="render many scenes, presets, thresholds and seeds on Dask",
        description="Render a job list (a TOML file, see configs/jobs/example.toml) or a list "
        "of scene files on Dask: an embedded local cluster by default, or an existing one with "
        "--scheduler. Every job writes OUT.exr, OUT.json and OUT.ckpt.npz atomically; a rerun "
        "skips finished jobs and resumes interrupted ones. Writes batch.json beside the outputs. "
        "Exit code 0: all done; 1: some jobs failed; 2: bad input; 130: interrupted.",
    )
    p.add_argument(
        "inputs",
        nargs="*",
        metavar="JOBS.toml | SCENE",
        help="a job file, or scene XML files (paths or globs)",
    )
    p.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="use this running Dask scheduler instead of a local cluster",
    )
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="worker processes of the local cluster (default: half the cores, at "
        "least 2; 0: a plain loop in this process, without Dask)",
    )
    p.add_argument(
        "--threads-per-worker",
        type=int,
        metavar="N",
        help="jobs at a time per local worker process (default 1)",
    )
    p.add_argument(
        "--retries", type=int, metavar="N", help="further attempts of a job that fails (default 2)"
    )
    p.add_argument(
        "--preset",
        action="append",
        metavar="NAME",
        help="preset (repeat for several; replaces the job file's presets)",
    )
    p.add_argument(
        "--threshold",
        type=float,
        action="append",
        metavar="T",
        help="threshold (repeat for several; replaces the job file's thresholds)",
    )
    p.add_argument(
        "--seed",
        type=int,
        action="append",
        metavar="N",
        help="seed (repeat for several; replaces the job file's seeds)",
    )
    p.add_argument("--max-spp", type=int, metavar="N", help="spp cap of every job")
    p.add_argument(
        "-D",
        dest="defines",
        action="append",
        default=[],
        metavar="key=value",
        help="scene parameter of every job, as for the mitsuba command (replaces "
        "the job file's defines)",
    )
    p.add_argument(
        "-o",
        "--output",
        metavar="PATTERN",
        help="output pattern, e.g. 'out/{scene}/{preset}-seed{seed}.exr' "
        "(placeholders: scene, scene_dir, preset, threshold, seed, defines, sensor, "
        "index and each -D name)",
    )
    p.add_argument(
        "-m",
        "--variant",
        default=None,
        help="Mitsuba variant (default auto: CUDA, then LLVM, then scalar_rgb)",
    )
    p.add_argument(
        "--summary",
        metavar="FILE.json",
        help="where batch.json goes (default: the folder that holds every output)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_batch)


def _jobs(args):
    from .. import batch

    if args.retries is not None and args.retries < 0:
        raise ValueError(f"--retries must be 0 or more, got {args.retries}")
    if not args.inputs:
        raise ValueError(
            "give a job file or scene files: progressive batch JOBS.toml, or "
            "progressive batch SCENE.xml ..."
        )
    defines = None
    if args.defines:
        from ..mitsuba import parse_defines  # does not import Mitsuba

        defines = parse_defines(args.defines)
    tomls = [i for i in args.inputs if i.lower().endswith(".toml")]
    if tomls:
        if len(args.inputs) > 1:
            raise ValueError("give one job file, or scene files, not both")
        overrides = {
            "presets": args.preset,
            "thresholds": args.threshold,
            "seeds": args.seed,
            "output": args.output,
            "max_spp": args.max_spp,
            "defines": defines,
        }
        jobs, options = batch.load_job_file(tomls[0], overrides=overrides)
        if args.variant is not None:
            import dataclasses

            jobs = [dataclasses.replace(j, variant=args.variant) for j in jobs]
        return jobs, options
    jobs = batch.jobs_from_scenes(
        args.inputs,
        presets=args.preset,
        thresholds=args.threshold,
        seeds=args.seed,
        defines=defines,
        output=args.output,
        variant=args.variant or "auto",
        max_spp=args.max_spp,
    )
    return jobs, {}


def _fmt(value, spec: str, none: str = "-") -> str:
    return none if value is None else format(value, spec)


def summary_table(result) -> str:
    """Per job: status, spp, stop reason, estimated error, time; then the totals."""
    rows = [("job", "status", "spp", "stop", "est. error", "time s", "attempts")]
    for j in result.jobs:
        rows.append(
            (
                j.name,
                j.status,
                _fmt(j.spp, "d"),
                j.stop_reason or "-",
                _fmt(j.estimated_error, ".4f"),
                _fmt(j.render_wall_s if j.status == "skipped" else j.job_s, ".1f"),
                str(j.attempts),
            )
        )
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    right = {2, 4, 5, 6}
    lines = [
        "  ".join(
            c.rjust(w) if i in right else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))
        ).rstrip()
        for r in rows
    ]
    lines.insert(1, "  ".join("-" * w for w in widths))
    for j in result.failed:
        lines.append(f"failed: {j.name}: {j.error}")
    return "\n".join(lines)


def cmd_batch(args) -> int:
    from .. import batch

    prog = "progressive batch"
    jobs, options = _jobs(args)
    g = command_guard()
    if args.workers == 0:
        # The plain loop renders in this thread, so nothing else would say that the Ctrl-C was
        # heard until the pass ends (the Dask engine says it once every worker has the stop).
        g.on_first = lambda: print(
            f"{prog}: stopping: the running job finishes its current "
            "pass and saves (Ctrl-C again abandons the pass)",
            file=sys.stderr,
            flush=True,
        )
    try:
        # The guard only records signals from here on (the batch polls them): the summary is
        # always written, however many Ctrl-Cs arrive.
        with interrupts.phase("loop"):
            result = batch.run_batch(
                jobs,
                scheduler=args.scheduler,
                workers=args.workers,
                threads_per_worker=args.threads_per_worker,
                retries=args.retries if args.retries is not None else options.get("retries"),
                summary_path=(args.summary if args.summary is not None else options.get("summary")),
                progress=not args.quiet,
                log=lambda text: print(f"{prog}: {text}", file=sys.stderr, flush=True),
                stop_event=g.stop_event,
                abandon_event=g.abandon_event,
            )
    except ImportError as exc:
        return fail(prog, exc)
    except ClusterStartFailed as exc:  # not bad input: nothing ran, and a rerun may well work
        print(f"{prog}: error: {one_line(exc, with_type=False)}", file=sys.stderr)
        return EXIT_JOBS_FAILED
    print(summary_table(result))
    counts = ", ".join(f"{n} {s}" for s, n in result.counts().items() if n)
    workers = f"{result.n_workers} worker{'s' * (result.n_workers != 1)}"
    where = {
        "local": f"a local cluster ({workers})",
        "scheduler": f"{result.scheduler} ({workers})",
        "in-process": "this process (no Dask)",
        "none": "no engine (nothing to render)",
    }[result.engine]
    print(
        f"{prog}: {counts} in {result.wall_s:.1f} s on {where}; wrote {result.summary_path}",
        file=sys.stderr,
    )
    if result.interrupted or g.interrupted:
        return EXIT_INTERRUPTED
    return EXIT_JOBS_FAILED if result.failed else 0


__all__ = ["EXIT_JOBS_FAILED", "add_batch", "cmd_batch", "summary_table"]
