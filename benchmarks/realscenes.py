"""Are the held-out real scenes in place, as pinned, and do they render? (materialised from git)

    python -m benchmarks.realscenes                 # write every scene into the cache, check it
    python -m benchmarks.realscenes --render        # ... and render each once (16 spp, llvm)
    python -m benchmarks.realscenes --width 128     # at another film width (default 256)
    python -m benchmarks.realscenes --mirrors DIR   # mirrors in DIR/<owner>+<name>/repo

Held-out real scenes are public Mitsuba 3 scenes at a pinned commit.

The list (:data:`MANIFEST`, ``benchmarks/realscenes.toml``, committed) names for each scene its
repository, commit, XML path, assets, licence, and the only changes made: the XML's own
``<default>`` parameters (``defines``, as ``mitsuba -D``) and literal text edits where the XML
has none (``xml_edits``), both limited to resolution, spp and sampler. The files themselves are
not committed (the Lego scene alone is 77 MB): :func:`materialise` writes them with
``git --git-dir=MIRROR show COMMIT:PATH`` into ``benchmarks/cache/realscenes/<name>-w<width>/``,
keeping
the repository's layout so that the XML's relative paths hold, and writes ``provenance.json``
beside them (repository, commit, licence, every path with its blob id, the edits).

These scenes are held out: the benchmark reports them apart from the suite, and no calibration
of the stop sees them.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

from benchmarks import toolkit as tk

MANIFEST = Path(__file__).with_name("realscenes.toml")
CACHE_DIR = tk.CACHE_DIR / "realscenes"
#: Where ``fetch`` leaves its mirrors here; ``--mirrors`` or REALSCENES_MIRRORS override it.
DEFAULT_MIRRORS = Path("/work/.mirror")


class RealSceneError(RuntimeError):
    """A mirror, commit or file of a real scene is missing or does not match the manifest."""


@dataclass(frozen=True)
class RealScene:
    """One entry of the manifest (see ``benchmarks/realscenes.toml`` for the keys)."""

    name: str
    repo: str
    commit: str
    scene: str
    assets: tuple
    licence: str
    size: tuple
    defines: dict
    xml_edits: tuple
    why: str

    def height_for(self, width: int) -> int:
        """The film height at ``width`` pixels, keeping the file's aspect."""
        return max(1, round(width * self.size[1] / self.size[0]))

    def defines_for(self, width: int) -> dict:
        """The ``-D`` values at film width ``width``."""
        size = {"width": width, "height": self.height_for(width)}
        return {k: v.format(**size) for k, v in self.defines.items()}

    def edits_for(self, width: int) -> list:
        size = {"width": width, "height": self.height_for(width)}
        return [[path, old, new.format(**size)] for path, old, new in self.xml_edits]

    def folder_for(self, width: int) -> Path:
        return CACHE_DIR / f"{self.name}-w{width}"


def load_manifest(path: Path = MANIFEST) -> dict[str, RealScene]:
    """The manifest's scenes by name, checked for the keys and a 40-hex commit."""
    with open(path, "rb") as f:
        data = tomllib.load(f)
    out = {}
    keys = set(RealScene.__dataclass_fields__)
    for entry in data.get("scene", []):
        if set(entry) != keys:
            raise RealSceneError(
                f"{path}: scene {entry.get('name')!r} has keys "
                f"{sorted(entry)}; expected {sorted(keys)}"
            )
        if len(entry["commit"]) != 40 or any(c not in "0123456789abcdef" for c in entry["commit"]):
            raise RealSceneError(f"{path}: scene {entry['name']!r}: commit must be 40 hex digits")
        out[entry["name"]] = RealScene(
            **{
                **entry,
                "assets": tuple(entry["assets"]),
                "size": tuple(entry["size"]),
                "xml_edits": tuple(tuple(e) for e in entry["xml_edits"]),
            }
        )
    return out


def mirror_dir(repo: str, mirrors: Path | None = None) -> Path:
    """The git directory of ``repo``'s mirror (``<mirrors>/<owner>+<name>/repo`` or ``.git``)."""
    root = Path(mirrors or os.environ.get("REALSCENES_MIRRORS") or DEFAULT_MIRRORS)
    for candidate in (root / repo.replace("/", "+") / "repo", root / f"{repo.split('/')[1]}.git"):
        if candidate.is_dir():
            return candidate
    raise RealSceneError(
        f"no git mirror of {repo} under {root}: run `git clone --mirror "
        f"https://github.com/{repo} {root / repo.replace('/', '+') / 'repo'}` or pass --mirrors"
    )


def _git(git_dir: Path, *args: str) -> bytes:
    proc = subprocess.run(["git", f"--git-dir={git_dir}", *args], capture_output=True)
    if proc.returncode != 0:
        raise RealSceneError(
            f"git {' '.join(args)} in {git_dir}: {proc.stderr.decode(errors='replace').strip()}"
        )
    return proc.stdout


def _blobs(git_dir: Path, commit: str, path: str) -> list[tuple[str, str]]:
    """(blob id, path) of the file ``path`` or of every file under the folder ``path``."""
    listing = _git(git_dir, "ls-tree", "-r", commit, "--", path).decode().splitlines()
    out = []
    for line in listing:
        meta, name = line.split("\t", 1)
        _mode, kind, blob = meta.split()
        if kind == "blob":
            out.append((blob, name))
    if not out:
        raise RealSceneError(f"{path} is not in commit {commit[:12]} of {git_dir}")
    return out


def materialise(scene: RealScene, *, width: int, mirrors: Path | None = None) -> Path:
    """Write ``scene``'s files at film width ``width`` into the cache (once); return the XML.

    Load the XML with ``defines=scene.defines_for(width)``. A folder whose
    ``provenance.json`` matches the manifest entry is reused as is.
    """
    folder = scene.folder_for(width)
    xml_path = folder / scene.scene
    provenance_path = folder / "provenance.json"
    edits = scene.edits_for(width)
    record = {
        "name": scene.name,
        "repo": scene.repo,
        "commit": scene.commit,
        "scene": scene.scene,
        "licence": scene.licence,
        "size": [width, scene.height_for(width)],
        "defines": scene.defines_for(width),
        "xml_edits": edits,
    }
    if provenance_path.exists():
        old = json.loads(provenance_path.read_text())
        if {k: old.get(k) for k in record} == record and xml_path.exists():
            return xml_path
    git_dir = mirror_dir(scene.repo, mirrors)
    files = []
    for path in (scene.scene, *scene.assets):
        files += _blobs(git_dir, scene.commit, path)
    unmatched = {path for path, _old, _new in edits} - {name for _b, name in files}
    if unmatched:
        raise RealSceneError(
            f"{scene.name}: xml_edits name {sorted(unmatched)}, which are not among its files"
        )
    for blob, name in files:
        data = _git(git_dir, "cat-file", "blob", blob)
        mine = [(old, new) for path, old, new in edits if path == name]
        if mine:
            text = data.decode()
            for old_text, new_text in mine:
                if text.count(old_text) != 1:
                    raise RealSceneError(
                        f"{scene.name}: edit {old_text!r} matches "
                        f"{text.count(old_text)} times in {name}, not once"
                    )
                text = text.replace(old_text, new_text)
            data = text.encode()
        target = folder / name
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(target.name + ".tmp")
        tmp.write_bytes(data)
        tmp.replace(target)
    record["files"] = [{"path": name, "blob": blob} for blob, name in files]
    tk.write_json(provenance_path, record)
    return xml_path


CLI = tk.Cli(
    __name__,
    __doc__,
    scenes=tk.Scenes(
        valid=lambda: tuple(load_manifest()), help="held-out scenes (default: all in the manifest)"
    ),
)
CLI.add_argument("--mirrors", type=Path, help="folder of git mirrors")
CLI.add_argument("--width", type=int, default=256, help="film width, pixels (default 256)")
CLI.add_argument(
    "--render", action="store_true", help="render each once at 16 spp and print its size and time"
)


def _main(args) -> int:
    scenes = load_manifest()
    try:
        paths = {
            n: materialise(scenes[n], width=args.width, mirrors=args.mirrors) for n in args.scenes
        }
    except RealSceneError as exc:
        raise tk.BadInput(exc) from None
    for name, path in paths.items():
        line = f"{name}: {path}"
        if args.render:
            import numpy as np

            import progressive

            start = time.perf_counter()
            result = progressive.render(
                str(path),
                defines=scenes[name].defines_for(args.width),
                preset=None,
                schedule="fixed",
                initial_spp=16,
                min_spp=16,
                max_spp=16,
                progress=False,
            )
            image = np.asarray(result.image)
            line += (
                f" | {image.shape[1]}x{image.shape[0]}, 16 spp in "
                f"{time.perf_counter() - start:.1f} s, mean {image.mean():.3g}, "
                f"variant {result.variant}"
            )
        print(line)
    return 0


main = CLI.entry(_main)


if __name__ == "__main__":
    raise SystemExit(main())
