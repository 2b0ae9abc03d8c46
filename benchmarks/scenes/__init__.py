"""The benchmark scene suite: small Mitsuba scenes defined in code, nothing downloaded.

Each scene is a :class:`BenchScene` in :data:`SCENES`, and :func:`scene_dict` builds its Mitsuba
scene dict (``mi.load_dict`` / :func:`progressive.mitsuba.load_scene` accept it). Every
dict is complete: a ``path`` integrator with a stated ``max_depth``, a ``perspective`` sensor
with ``fov_axis = "x"``, an ``hdrfilm`` with a **box** reconstruction filter (so passes add up
as sample counts and ``render_pixels`` works) and an ``independent`` sampler (16 spp by default;
the renderers pass their own spp).

The first three scenes are the lighting set-ups of Rushmeier et al. (1995), Sect. 1.1, in one
furnished room (:mod:`benchmarks.scenes.room`): ``downlights``, ``wall_washers`` and
``indirect_fluorescent``. They use the paper's 35 deg horizontal field of view and its
512 x 360 aspect (128 x 90 in the suite). The others add what the room lacks: the Cornell box,
glossy metals, textures, a low-light corridor and a caustic.

Variants (keyword arguments of every ``build`` and of :func:`scene_dict`; the defaults give the
suite scene):

``view`` : ``"left" | "middle" | "right"``
    The paper's three camera views. In the room the camera pans 22 deg to either side; the other
    scenes orbit their camera 6 deg about its target.
``camera_shift_frac`` : float
    Translate the camera (origin and target together) sideways, to the viewer's right, by this
    fraction of the width of the view at the camera's target distance: content at that depth
    moves by ``camera_shift_frac * width`` pixels (nearer content more, farther less, as a real
    misregistration). 0.01 is the paper's "warped" case, ~1% of the image width.
``max_depth`` : int or None
    The ``path`` integrator's ``max_depth`` (None: the scene's own, see :data:`DEFAULT_MAX_DEPTH`).
``light_scale``, ``aim_deg``, ``albedo_scale`` (the room only)
    The input errors of a lighting simulation: each luminaire's output and aim, each surface's
    reflectance (see :mod:`benchmarks.scenes.room`).

Determinism: a dict holds only numbers, strings, ``mi.ScalarTransform4f`` and (``textured``) a
``mi.Bitmap`` made from a seeded numpy array, so two builds render identically with one seed.
A bitmap's ``repr`` does not show its pixels, so its content hash is part of its key in the
dict: a cache keyed on ``repr(scene_dict)`` (``benchmarks/references.py``) sees a changed texture.

    >>> from benchmarks.scenes import SCENES, scene_dict
    >>> list(SCENES)[:3]
    ['downlights', 'wall_washers', 'indirect_fluorescent']
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

from . import others, room
from ._common import DEFAULT_MAX_DEPTH, VIEWS

__all__ = ["BenchScene", "CASES", "DEFAULT_MAX_DEPTH", "ROOM_SCENES", "SCENES", "VIEWS", "scene_dict"]


@dataclass(frozen=True)
class BenchScene:
    """One suite scene.

    Attributes
    ----------
    name : str
        Key in :data:`SCENES`.
    description : str
        One line.
    difficulty : str
        ``"easy"``, ``"medium"`` or ``"hard"`` for a path tracer.
    width, height : int
        Suite resolution in pixels.
    build : callable
        ``build(width, height, **variant) -> dict``, a Mitsuba scene dict.
    """

    name: str
    description: str
    difficulty: str
    width: int
    height: int
    build: Callable[..., dict] = field(repr=False)

    def __post_init__(self) -> None:
        if self.difficulty not in ("easy", "medium", "hard"):
            raise ValueError(f"difficulty must be easy, medium or hard, got {self.difficulty!r}")


#: The paper's three lighting set-ups (Sect. 1.1), in the room.
ROOM_SCENES = ("downlights", "wall_washers", "indirect_fluorescent")

#: The suite, easiest first within each group: the paper's room, then the rest.
SCENES: dict[str, BenchScene] = {s.name: s for s in [
    BenchScene("downlights", "Furnished room lit by six ceiling spot lights aimed straight down "
               "(the paper's downlights)", "easy", 128, 90, room.build_downlights),
    BenchScene("wall_washers", "Furnished room lit by six spot lights grazing two walls, bright "
               "scallops (the paper's wall washers)", "medium", 128, 90, room.build_wall_washers),
    BenchScene("indirect_fluorescent", "Furnished room lit only off the ceiling by two uplit "
               "tube fixtures (the paper's indirect fluorescents)", "medium", 128, 90,
               room.build_indirect_fluorescent),
    BenchScene("cornell_box", "Mitsuba's Cornell box (area light, diffuse walls), square",
               "easy", 96, 96, others.build_cornell_box),
    BenchScene("textured", "Checkerboard floor and seeded bitmap textures on walls and a box, "
               "under an area light", "easy", 128, 90, others.build_textured),
    BenchScene("glossy_metal", "Rough gold, copper and aluminium spheres and a rough-plastic "
               "box under a large soft light", "medium", 128, 90, others.build_glossy_metal),
    BenchScene("dim", "Corridor lit by one weak sconce and a faint exit light, mean ~1 cd/m^2 "
               "at 100 cd/m^2 per unit", "medium", 128, 90, others.build_dim),
    BenchScene("caustic", "Glass sphere focusing a small bright light onto the floor, light "
               "also seen in a mirror", "hard", 128, 90, others.build_caustic),
]}

#: Scenes beyond the suite that show one failure case each (not in :data:`SCENES`, so the
#: suite's benchmarks do not run them); :func:`scene_dict` builds them too.
CASES: dict[str, BenchScene] = {s.name: s for s in [
    BenchScene("thin_wires", "A fence of sub-pixel dark wires before a light wall, their shadows "
               "cast by a small bright light (the denoiser's thin-geometry case)", "hard", 128,
               90, others.build_thin_wires),
]}


def scene_dict(name: str, *, width: int | None = None, height: int | None = None,
               **variant) -> dict:
    """The Mitsuba scene dict of suite scene ``name``.

    Parameters
    ----------
    name : str
        A key of :data:`SCENES` or :data:`CASES`.
    width, height : int, optional
        Film size in pixels; default the scene's suite size. Give one and the other follows the
        scene's aspect ratio.
    **variant
        ``view``, ``camera_shift_frac``, ``max_depth`` (see the module docstring).

    Raises
    ------
    KeyError
        For an unknown scene name (the message lists the valid ones).
    ValueError, TypeError
        For a bad size or variant.
    """
    known = {**SCENES, **CASES}
    if name not in known:
        raise KeyError(f"unknown scene {name!r}; valid: {', '.join(known)}")
    s = known[name]
    if width is None and height is None:
        width, height = s.width, s.height
    elif height is None:
        height = max(1, round(width * s.height / s.width))
    elif width is None:
        width = max(1, round(height * s.width / s.height))
    return s.build(width, height, **variant)
