"""``progressive render``: the drop-in for the ``mitsuba`` command."""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

from ._common import EXIT_INTERRUPTED, STARTED_AT, command_guard, owns_process

#: tev's own default address (kept here as text: the CLI's help must not import the package).
TEV_DEFAULT = "127.0.0.1:14158"


#: The settings the command line sets: flag, setting, metavar, type, and the group of flags of
#: which one may be given. A bool setting is a switch. Their help (and valid values) comes from
#: the Settings declaration when help is shown, and their values are checked by the settings,
#: with the same messages as every other entry point; the table itself cannot import the
#: declaration (parsing the command line loads no numerics), so tests/test_settings_declared.py
#: checks its types against it.
SETTING_FLAGS = (
    ("--quality", "quality", "JOD", float, "target"),
    ("--threshold", "threshold", "T", float, "target"),
    ("--unit", "unit", "UNIT", str, None),
    ("--model", "model", "MODEL", str, None),
    ("--min-spp", "min_spp", "N", int, None),
    ("--max-spp", "max_spp", "N", int, None),
    ("--time-limit", "time_limit_s", "S", float, None),
    ("--schedule", "schedule", "NAME", str, None),
    ("--ppd", "ppd", "N", float, None),
    ("--luminance-scale", "luminance_scale", "S", float, None),
    ("--adaptive", "adaptive", None, bool, None),
    ("--tile", "tile_px", "PX", int, None),
    ("--denoise", "denoise", "NAME", str, None),
)
#: What the command adds to a setting's own help.
_CLI_HELP = {"denoise": "; writes it as OUT.exr and the raw one as OUT.noisy.exr"}


def setting_help(setting: str) -> str:
    """A setting flag's help: the declaration's line, its valid values, the command's note."""
    from ..settings import choices, field_doc
    from ..units import UNITS

    text = field_doc(setting)
    if setting == "unit":
        text += ": " + "; ".join(f"{name}: {u.description}" for name, u in UNITS.items())
    else:
        try:
            text += " (one of: " + ", ".join(choices(setting)) + ")"
        except KeyError:  # a setting without a fixed set of values
            pass
    return text + _CLI_HELP.get(setting, "")


class _Help(argparse.HelpFormatter):
    """Settings flags' help from the Settings declaration, looked up only when help is shown."""

    def _get_help_string(self, action):
        if getattr(action, "setting", None):
            return setting_help(action.setting).replace("%", "%%")
        return super()._get_help_string(action)


def _add_setting_flags(p) -> None:
    groups = {}
    for flag, setting, metavar, kind, group in SETTING_FLAGS:
        target = p
        if group is not None:
            if group not in groups:
                groups[group] = p.add_mutually_exclusive_group()
            target = groups[group]
        if kind is bool:
            action = target.add_argument(
                flag, dest=setting, action="store_true", default=None, help="(from the settings)"
            )
        else:
            action = target.add_argument(
                flag, dest=setting, type=kind, metavar=metavar, help="(from the settings)"
            )
        action.setting = setting


def add_render(sub) -> None:
    p = sub.add_parser(
        "render",
        formatter_class=_Help,
        help="render a scene until the visible error is below a threshold",
        description="Render a Mitsuba scene in passes and stop when the estimated visible "
        "(CSF-filtered) error is below the threshold. With no scene, renders the built-in "
        "Cornell box. Writes OUT.exr and OUT.json (and OUT.png with --plot).",
    )
    p.add_argument("scene", nargs="?", help="scene XML file (default: the built-in Cornell box)")
    p.add_argument(
        "-o",
        "--output",
        metavar="OUT.exr",
        help="output EXR (default: the scene's name, or cornell_box.exr)",
    )
    source = p.add_mutually_exclusive_group()
    source.add_argument("--preset", default=None, help="a shipped preset (default preview)")
    source.add_argument("--config", metavar="FILE", help="your own TOML settings file")
    _add_setting_flags(p)
    p.add_argument(
        "--aux",
        action="store_true",
        help="with --denoise, also write OUT.albedo.exr and OUT.normal.exr",
    )
    p.add_argument("--seed", type=int, default=0, metavar="N", help="base seed (default 0)")
    p.add_argument(
        "-D",
        dest="defines",
        action="append",
        default=[],
        metavar="key=value",
        help="scene parameter, as for the mitsuba command",
    )
    p.add_argument(
        "-m",
        "--variant",
        default="auto",
        help="Mitsuba variant (default auto: CUDA, then LLVM, then scalar_rgb)",
    )
    p.add_argument("--sensor", type=int, default=0, metavar="I", help="sensor index (default 0)")
    p.add_argument("--checkpoint", action="store_true", help="write OUT.ckpt.npz after every pass")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue from OUT.ckpt.npz if it exists (implies --checkpoint)",
    )
    p.add_argument(
        "--plot",
        action="store_true",
        help="also write OUT.png (the convergence curve), OUT.error.png (the final "
        "error per region) and, with --adaptive, OUT.spp.png (samples per pixel)",
    )
    p.add_argument(
        "--tev",
        nargs="?",
        const=TEV_DEFAULT,
        metavar="HOST:PORT",
        help="send every pass to a running tev viewer, as the image OUT.exr with "
        f"its estimated error per region (default address {TEV_DEFAULT}, tev's own)",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_render)


def _output_path(args) -> Path:
    from ..outputs import check_output

    if args.output is not None:
        if not args.output.strip():
            raise ValueError(
                "-o/--output is empty: give a file name such as out.exr, or leave "
                "it out for the scene's name"
            )
        out = Path(args.output)
    elif args.scene:
        out = Path(Path(args.scene).stem + ".exr")
    else:
        out = Path("cornell_box.exr")
    return check_output(out)


#: Exit code when the time limit ran out before any pass: nothing was written.
EXIT_NOTHING_RENDERED = 1


def _nothing_rendered_message(limit_s: float) -> str:
    return (
        f"progressive render: the time limit ({limit_s:g} s, counted from the command's "
        "start) ran out before the first pass; nothing written"
    )


class _StartupDeadline:
    """Ends the command when its time limit passes before the first pass has finished.

    The loop checks its deadline between renderer calls, but until the first call returns the
    command is importing Mitsuba, starting Dr.Jit's LLVM backend, loading the scene and tracing
    the kernel, none of which can be cut short from inside; under load that took longer than a
    2 s limit (3.3 s, benchmarks/RESULTS.md, "Time limit under load"). A timer thread then
    prints the loop's own "nothing written" line and exits at once (nothing is written before
    a pass exists, so nothing is lost). The first finished pass (its progress event) disarms it;
    from there the loop's own deadline holds. It fires at the limit itself: the thread needs
    Python's lock, which a long C call (loading libLLVM, starting the backend) can hold for
    0.1-0.2 s, and that is the slack the target allows (10% of the limit, at least 0.2 s).
    """

    def __init__(self, started_at: float, *, enabled: bool) -> None:
        import threading

        self.started_at = started_at
        self.enabled = enabled
        self.limit_s = 0.0
        self._done = threading.Event()
        self._timer = None

    def arm(self, limit_s: float) -> None:
        """(Re)start the timer for ``limit_s`` (0: no limit, nothing armed)."""
        import threading

        self.cancel()
        self.limit_s = limit_s
        if not self.enabled or limit_s <= 0:
            return
        self._done.clear()
        self._timer = threading.Timer(
            max(0.0, self.started_at + limit_s - time.perf_counter()), self._fire
        )
        self._timer.daemon = True
        self._timer.start()

    def _fire(self) -> None:
        if self._done.is_set():
            return
        try:
            sys.stderr.write(_nothing_rendered_message(self.limit_s) + "\n")
            sys.stderr.flush()
        finally:
            os._exit(EXIT_NOTHING_RENDERED)

    def hook(self, progress):
        """A progress callable that disarms the deadline at the first pass, then forwards."""

        def forward(event):
            if event.spp > 0:
                self.cancel()
            if progress is not None:
                progress(event)

        return forward

    def cancel(self) -> None:
        self._done.set()
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None


def _scene_after_tev(args) -> None:
    # `--tev scene.xml` (the address left out) reads the scene as the address: a value that is
    # a scene file is the scene, and the address tev's default.
    value = args.tev
    if value and args.scene is None and (value.lower().endswith(".xml") or Path(value).is_file()):
        args.scene, args.tev = value, TEV_DEFAULT


def _print_live_warning(original):
    """A ``warnings.showwarning`` that prints a live-view warning as one line (over the bar)."""
    from ..errors import LiveViewWarning

    def show(message, category, filename, lineno, file=None, line=None):
        if not issubclass(category, LiveViewWarning):
            return original(message, category, filename, lineno, file, line)
        from tqdm import tqdm

        tqdm.write(f"progressive render: warning: {message}", file=sys.stderr)

    return show


def _check_flags_apply(args, settings) -> None:
    """Refuse a flag that the render's settings would ignore (after the scene's own settings,
    before any pass): it would otherwise be dropped without a word."""
    if args.aux and settings.denoise == "none":
        raise ValueError(
            "--aux writes the denoiser's albedo and normal buffers: add --denoise "
            "oidn (or denoise in the settings), or drop --aux"
        )
    if args.tile_px is not None and not settings.adaptive:
        raise ValueError(
            f"--tile {args.tile_px} sets the region size of the adaptive render: "
            f"add --adaptive (or adaptive = true in the settings), or drop --tile"
        )


def cmd_render(args) -> int:
    from .. import settings as settings_mod
    from ..loop.schedule import as_int_seed

    g = command_guard()
    _scene_after_tev(args)
    out = _output_path(args)
    # The flags' settings; the rules between them (a ppd means a display, ...) are the settings'.
    overrides = {setting: getattr(args, setting) for _, setting, *_ in SETTING_FLAGS}
    overrides["tev"] = args.tev  # its flag takes an optional value: added by hand (add_render)
    preset = args.preset if args.config is None or args.preset else None
    if args.config is None and preset is None:
        preset = settings_mod.DEFAULT_PRESET
    resolved = settings_mod.resolve(
        preset=preset, config=args.config, **overrides
    )  # fail before Mitsuba loads
    as_int_seed(args.seed)
    # Armed before Mitsuba loads: its import and start are what can outlast a short limit. Only
    # where this process is the command (never inside a caller's process), and not on a
    # resume, which has the checkpoint's samples to write whatever happens.
    deadline = _StartupDeadline(STARTED_AT, enabled=owns_process() and not args.resume)
    deadline.arm(resolved.time_limit_s)
    try:
        return _render(args, g, out, preset, overrides, resolved, deadline)
    finally:
        deadline.cancel()


def _render(args, g, out, preset, overrides, resolved, deadline) -> int:
    from .. import api, interrupts
    from .. import settings as settings_mod
    from ..errors import AdjustedSetting
    from ..outputs import remove_temporaries, write_maps, write_plot, write_render

    if resolved.denoise != "none":
        from ..denoise import get_denoiser

        get_denoiser(resolved.denoise)  # a missing package fails before Mitsuba loads too

    from .. import mitsuba as adapter

    defines = adapter.parse_defines(args.defines)
    if defines and not args.scene:
        raise ValueError("-D sets parameters of a scene XML file; give one, or drop -D")
    variant, warning = adapter.select_variant(args.variant)
    adapter.log_to_stderr()  # Mitsuba's own warnings stay off stdout
    if warning:
        print(f"progressive render: warning: {warning}", file=sys.stderr)
    scene_arg = args.scene if args.scene else adapter.default_scene_dict()
    scene = adapter.load_scene(scene_arg, defines=defines)
    with warnings.catch_warnings():
        # Its notes (a replaced sampler, ...) are printed below, once, as one line each.
        warnings.simplefilter("ignore", RuntimeWarning)
        renderer = adapter.MitsubaRenderer(scene, sensor=args.sensor)
    for note in renderer.notes:
        print(f"progressive render: warning: {note}", file=sys.stderr)
    if warning:
        renderer.notes.insert(0, warning)  # printed above; in OUT.json's notes, as the API's
    if renderer.perceptual is not None:
        # The scene's own <integrator type="perceptual"> settings, under the flags.
        preset, overrides = settings_mod.with_scene_settings(
            preset=settings_mod.PRESET_NOT_GIVEN if args.preset is None else args.preset,
            config=args.config,
            overrides=overrides,
            scene=renderer.perceptual,
        )
        resolved = settings_mod.resolve(preset=preset, config=args.config, **overrides)
        if resolved.time_limit_s != deadline.limit_s:
            deadline.arm(resolved.time_limit_s)  # the scene's own limit replaces the flags' one
    _check_flags_apply(args, resolved)
    checkpoint = out.with_suffix(".ckpt.npz") if (args.checkpoint or args.resume) else None
    if checkpoint is not None:
        remove_temporaries(out)  # what a killed earlier run left mid-write

    g.on_first = lambda: print(
        "\nprogressive render: stopping after this pass and saving (press Ctrl-C again to "
        "abandon the pass)",
        file=sys.stderr,
    )
    progress = not args.quiet
    if deadline.limit_s > 0:
        from ..progress import ProgressBar

        progress = deadline.hook(ProgressBar() if progress else None)
    try:
        with warnings.catch_warnings():  # restores showwarning
            # AdjustedSetting: printed below from the result's notes, once, as one line each.
            warnings.simplefilter("ignore", AdjustedSetting)
            warnings.showwarning = _print_live_warning(warnings.showwarning)
            result = api.render_renderer(
                renderer,
                preset=preset,
                config=args.config,
                seed=args.seed,
                overrides=overrides,
                progress=progress,
                stop_event=g.stop_event,
                checkpoint=checkpoint,
                resume=args.resume,
                scene_id=api.scene_key(scene_arg, defines),
                variant=variant,
                start_s=STARTED_AT,
                live_name=str(out),
            )
    finally:
        deadline.cancel()
    for note in result.notes:
        if note not in renderer.notes:
            print(f"progressive render: warning: {note}", file=sys.stderr)

    if result.spp == 0:
        if result.stop_reason == "time_limit":
            print(_nothing_rendered_message(result.settings.time_limit_s), file=sys.stderr)
            return EXIT_NOTHING_RENDERED
        print(
            "progressive render: interrupted before the first pass finished; nothing written",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    with interrupts.phase("saving"):  # a further Ctrl-C now waits for the files
        written = [
            str(p)
            for p in write_render(
                out,
                result,
                {
                    "scene": args.scene or "built-in cornell_box",
                    "output": str(out),
                    "checkpoint": str(checkpoint) if checkpoint else None,
                },
                aux=args.aux,
            )
        ]
        if args.plot:
            written.append(str(write_plot(out.with_suffix(".png"), result)))
            written += [str(p) for p in write_maps(out, result)]
    from ..units import get_unit

    s = result.settings
    unit = get_unit(s.unit)
    err = "n/a" if result.estimated_error is None else unit.format(result.estimated_error)
    goal = f"{s.quality:g} JOD = " if s.quality > 0 else ""
    den_t = (result.denoise or {}).get("threshold", s.threshold)
    # The denoised frame is held to the calibration's stricter denoised table.
    den = f", the denoised frame {unit.format(den_t)}" if unit.better(den_t, s.threshold) else ""
    if unit.higher_is_better:  # the estimate is the quality itself: "9.52 JOD estimated"
        # The target the user asked for (the quality), not the margin above it the stop waits for.
        from ..quality import asked_target

        asked = asked_target(s.quality, s.threshold)
        summary = (
            f"{err} estimated, target {unit.format(asked, 'g')} at "
            f"{result.ppd:.3g} ppd, {result.stop_reason}"
        )
    else:
        summary = (
            f"{result.stop_reason} (estimated error {err}, target {goal}"
            f"{unit.format(s.threshold)} {s.unit}{den} at {result.ppd:.3g} ppd)"
        )
    print(
        f"progressive render: {result.spp} spp, {summary} in {result.wall_s:.1f} s; wrote "
        f"{', '.join(written)}",
        file=sys.stderr,
    )
    # An acknowledged Ctrl-C exits 130 even when its pass was the last one anyway.
    return EXIT_INTERRUPTED if g.interrupted else 0
