"""The benchmarks' toolkit (benchmarks/toolkit/) and the rules every benchmark script keeps.

Every runnable script (a module of ``benchmarks/`` with a ``__main__`` block): its ``--help``
works, its docstring's first line is the question it answers, its command line is the toolkit's
(:class:`benchmarks.toolkit.Cli`), and nothing in ``benchmarks/`` uses a private name of
``progressive`` or ``metric_core`` (scikit-image's habit: private modules, public names).
"""

from __future__ import annotations

import ast
import importlib
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from benchmarks import toolkit as tk

ROOT = Path(__file__).resolve().parent.parent
BENCH = ROOT / "benchmarks"
PACKAGES = ("progressive", "metric_core")


def _scripts() -> list[str]:
    return sorted(
        p.stem for p in BENCH.glob("*.py") if p.stem != "__init__" and "__main__" in p.read_text()
    )


SCRIPTS = _scripts()


def _sources():
    return sorted(p for p in BENCH.rglob("*.py") if "cache" not in p.parts)


def test_there_are_the_scripts_this_test_knows_of():
    # A guard on the glob above: the suite has its 21 commands (the judge's one among them).
    assert len(SCRIPTS) >= 21 and {"judge", "presets_bench", "samples_saved"} <= set(SCRIPTS)


@pytest.mark.parametrize("name", SCRIPTS)
def test_help_works_and_names_the_command(name, capsys):
    module = importlib.import_module(f"benchmarks.{name}")
    with pytest.raises(SystemExit) as exc:
        module.main(["--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: python -m benchmarks.{name}")
    first = module.__doc__.strip().splitlines()[0]
    # argparse wraps at hyphens too: compare without any white space.
    assert "".join(first.split()) in "".join(out.split()), "the help opens with the question"


@pytest.mark.parametrize("name", SCRIPTS)
def test_first_docstring_line_is_a_question(name):
    doc = ast.get_docstring(ast.parse((BENCH / f"{name}.py").read_text()))
    first = doc.splitlines()[0]
    assert "?" in first, f"benchmarks/{name}.py: {first!r} is not the question it answers"
    assert len(first) <= 110, f"benchmarks/{name}.py: the question is over one line"


@pytest.mark.parametrize("name", SCRIPTS)
def test_command_line_is_the_toolkits(name):
    module = importlib.import_module(f"benchmarks.{name}")
    assert isinstance(module.CLI, tk.Cli) and module.CLI.module == f"benchmarks.{name}"
    text = (BENCH / f"{name}.py").read_text()
    assert "ArgumentParser(" not in text, "parsers are made by benchmarks.toolkit.Cli"


def _private_names_of_the_packages() -> set[str]:
    """Every ``_name`` (not dunder) defined as a function, method or class in the packages."""
    names = set()
    for package in PACKAGES:
        for path in (ROOT / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                    if node.name.startswith("_") and not node.name.startswith("__"):
                        names.add(node.name)
    return names


def _private_uses(path: Path, private: set[str]) -> list[str]:
    tree = ast.parse(path.read_text())
    bound, found = set(), []

    def is_private(part: str) -> bool:
        return part.startswith("_") and not part.startswith("__")

    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in PACKAGES:
                    bound.add((alias.asname or alias.name).split(".")[0])
                    if any(is_private(p) for p in alias.name.split(".")):
                        found.append(f"line {node.lineno}: import {alias.name}")
        elif (
            isinstance(node, ast.ImportFrom)
            and node.module
            and node.level == 0
            and node.module.split(".")[0] in PACKAGES
        ):
            if any(is_private(p) for p in node.module.split(".")):
                found.append(f"line {node.lineno}: from {node.module} import ...")
            for alias in node.names:
                bound.add(alias.asname or alias.name)
                if is_private(alias.name):
                    found.append(f"line {node.lineno}: from {node.module} import {alias.name}")
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and is_private(node.attr):
            owner = node.value.id if isinstance(node.value, ast.Name) else None
            if owner in bound or (owner != "self" and node.attr in private):
                found.append(f"line {node.lineno}: .{node.attr}")
    return found


#: Private uses waiting for their public names (none left: ``denoise_min_spp`` and
#: ``MitsubaRenderer.native_pass`` came with issue 21). An entry is removed with the script's
#: change to the public name; the test below fails on any other use, and on an entry no longer
#: needed.
PENDING: dict[str, set[str]] = {}


def test_no_private_name_of_the_packages_is_used_in_benchmarks():
    private = _private_names_of_the_packages()
    found = {}
    for path in _sources():
        name = str(path.relative_to(ROOT))
        uses = {u.split(": ", 1)[1] for u in _private_uses(path, private)}
        if uses != PENDING.get(name, set()):
            found[name] = sorted(uses)
    assert not found, f"private names used (or a PENDING entry no longer needed): {found}"


def test_the_private_use_check_can_fail(tmp_path):
    # The check above must see each kind of reach into a package's privates.
    bad = tmp_path / "bad.py"
    bad.write_text(
        "import progressive.denoise._judge as j\n"
        "from progressive.mitsuba import _mi\n"
        "from progressive import mitsuba as adapter\n"
        "adapter._mi()\n"
        "r = adapter.MitsubaRenderer({})\n"
        "r._raw_sums()\n"
    )
    uses = _private_uses(bad, _private_names_of_the_packages())
    assert len(uses) == 4, uses


def test_scripts_import_no_private_name_of_each_other():
    found = []
    for path in _sources():
        if "toolkit" in path.parts:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (
                node.level or (node.module or "").startswith("benchmarks")
            ):
                found += [
                    f"{path.name}:{node.lineno} {a.name}"
                    for a in node.names
                    if a.name.startswith("_") and path.parent.name != "scenes"
                ]
    assert not found, found


# --- the command line ---------------------------------------------------------------------------


def _cli(**kw) -> tk.Cli:
    return tk.Cli("benchmarks.demo", "What does the demo answer?\n\nMore.", **kw)


def test_scenes_is_a_list_and_takes_commas_too():
    cli = _cli(scenes=tk.Scenes(valid=("a", "b", "c"), default=("b",)))
    assert cli.parse([]).scenes == ["b"]
    assert cli.parse(["--scenes", "a", "c"]).scenes == ["a", "c"]
    assert cli.parse(["--scenes", "a,c", "b"]).scenes == ["a", "c", "b"]
    with pytest.raises(tk.BadInput, match=r"unknown scene 'd' \(valid: a, b, c\)"):
        cli.parse(["--scenes", "a,d"])


def test_scenes_default_may_follow_other_flags():
    cli = _cli(
        small=True,
        scenes=tk.Scenes(
            valid=("a", "b"), default=lambda args: ("a",) if args.small else ("a", "b")
        ),
    )
    assert cli.parse(["--small"]).scenes == ["a"] and cli.parse([]).scenes == ["a", "b"]


def test_suite_is_the_default_scene_list():
    from benchmarks.scenes import SCENES

    assert _cli(scenes=tk.Scenes()).parse([]).scenes == list(SCENES)


def test_reanalyse_reads_the_default_file_or_the_one_given(tmp_path):
    cli = _cli(out=True, reanalyse=True)
    assert tk.saved_results(cli.parse([]), "x.json") is None
    assert (
        tk.saved_results(cli.parse(["--out", str(tmp_path), "--reanalyse"]), "x.json")
        == tmp_path / "x.json"
    )
    assert tk.saved_results(cli.parse(["--reanalyse", "y.json"]), "x.json") == Path("y.json")


def test_bad_input_is_one_line_and_exit_2(capsys):
    def run(args):
        raise tk.BadInput("--thing 3: give a thing between 0 and 1")

    assert _cli().main([], run) == 2
    assert capsys.readouterr().err == "benchmarks.demo: --thing 3: give a thing between 0 and 1\n"


def test_checks_run_before_the_judge_is_asked_for(capsys, monkeypatch):
    # An option's own check comes first: a user without the judge still learns of the typo.
    from benchmarks.toolkit import judging

    def missing():
        raise tk.JudgeMissing("the judge needs ColorVideoVDP, which is not installed")

    monkeypatch.setattr(judging, "require", missing)

    def check(args):
        raise tk.BadInput("--ppd 0: give the display's pixels per degree")

    assert _cli(judge=True).main([], lambda a: 0, check=check) == 2
    assert "--ppd 0" in capsys.readouterr().err
    assert _cli(judge=True).main([], lambda a: 0) == 2
    assert "not installed" in capsys.readouterr().err
    assert _cli(judge=True, reanalyse=True).main(["--reanalyse"], lambda a: 0) == 0


def test_unknown_scene_of_a_script_is_one_line_before_anything_runs():
    out = subprocess.run(
        [sys.executable, "-m", "benchmarks.references", "--scenes", "cornel_box"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2 and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(
        "benchmarks.references: unknown scene 'cornel_box' (valid: "
    )


def test_reanalysing_a_missing_file_names_it_and_the_fix(tmp_path, capsys):
    from benchmarks import adaptive_bench

    assert adaptive_bench.main(["--out", str(tmp_path), "--reanalyse"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"no saved results at {tmp_path / 'adaptive_full.json'}" in err[0]
    assert "without --reanalyse first" in err[0]


# --- results and caches -------------------------------------------------------------------------


def test_write_json_is_atomic_json_with_a_newline(tmp_path):
    path = tk.write_json(tmp_path / "new" / "r.json", {"a": np.float32(0.5)}, default=float)
    assert path.read_text() == '{\n "a": 0.5\n}\n'
    assert [p.name for p in path.parent.iterdir()] == ["r.json"]  # no temporary left


def test_strict_json_writes_nan_as_null(tmp_path):
    path = tk.write_json(tmp_path / "s.json", {"e": float("nan"), "v": np.arange(2)}, strict=True)
    assert json.loads(path.read_text()) == {"e": None, "v": [0, 1]}


def test_read_json_refuses_a_broken_file(tmp_path):
    (tmp_path / "b.json").write_text("{")
    with pytest.raises(tk.BadInput, match="is not JSON"):
        tk.read_json(tmp_path / "b.json")


def test_cache_key_is_the_first_16_hex_of_sha256():
    # sha256("abc") = ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad (FIPS 180-2)
    assert tk.cache_key("abc") == "ba7816bf8f01cfea"


def test_json_cache_keeps_values_of_its_version_only(tmp_path):
    path = tmp_path / "j.json"
    c = tk.JsonCache(path, version="0.5.7")
    c["60|100|spp4"] = 9.1
    c.save()
    # The layout the unit study's JOD caches have always had.
    assert json.loads(path.read_text()) == {"cvvdp_version": "0.5.7", "jod": {"60|100|spp4": 9.1}}
    assert tk.JsonCache(path, version="0.5.7") == {"60|100|spp4": 9.1}
    assert tk.JsonCache(path, version="0.6.0") == {}
    flat = tk.JsonCache(tmp_path / "f.json")
    flat["k"] = 1
    flat.save()
    assert json.loads((tmp_path / "f.json").read_text()) == {"k": 1}


def test_cached_arrays_compute_once(tmp_path):
    calls = []

    def make():
        calls.append(1)
        return {"spp1": np.ones((2, 2, 3), np.float32)}

    a = tk.cached_arrays(tmp_path / "c.npz", make)
    b = tk.cached_arrays(tmp_path / "c.npz", make)
    assert (
        len(calls) == 1 and np.array_equal(a["spp1"], b["spp1"]) and b["spp1"].dtype == np.float32
    )


# --- measurement helpers ------------------------------------------------------------------------


def test_debias_removes_the_reference_in_quadrature():
    assert tk.debias(5.0, 3.0) == 4.0  # 3-4-5
    assert tk.debias(1.0, 2.0) == 0.0


def test_crossing_spp_interpolates_in_log2_spp():
    # 8.0 at 4 spp, 9.0 at 16: 8.5 is half-way in log2, at 8 spp.
    points = [(2, 7.0), (4, 8.0), (16, 9.0)]
    assert tk.crossing_spp(points, 8.5) == pytest.approx(8.0)
    assert tk.crossing_spp(points, 6.0) == 2.0
    assert tk.crossing_spp(points, 9.5) is None
    assert tk.crossing_spp({"16": 9.0, "4": 8.0}.items(), 9.0) == 16.0  # JSON keys, unsorted
    assert tk.crossing_spp([], 8.0) is None


def test_doubling_and_fmt():
    assert tk.doubling(4, 64) == (4, 8, 16, 32, 64) and tk.doubling(4, 63) == (4, 8, 16, 32)
    assert tk.fmt(None) == "–" and tk.fmt(0.123) == "0.12" and tk.fmt(3, "{:.0f}") == "3"
    assert math.isnan(float(tk.fmt(float("nan"))))
