"""The tev live view, against a real TCP server that decodes tev's protocol (tests/tev_server.py).

Connect, every pass updated in place, names, sizes, channels and pixel values; a viewer that is
not running, hangs up mid-render or stalls costs one warning and changes nothing in the result;
bad addresses are refused before any rendering.
"""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
import warnings
from pathlib import Path

import numpy as np
import pytest
from cli_errors import one_line_error
from fake_renderer import FakeRenderer
from tev_server import TevServer, decode, free_port

import progressive
from progressive import settings as settings_mod
from progressive.errors import LiveViewWarning
from progressive.live import DEFAULT_ADDRESS, LiveView, TevConnection, _view, parse_address
from progressive.loop import run

SCENE = Path(__file__).parent / "data" / "small.xml"
CLI = [sys.executable, "-m", "progressive.cli"]
RGB = ["R", "G", "B"]
MAP = "estimate.jod"  # the presets' unit


def clean_image(h=40, w=56):
    y, x = np.mgrid[0:h, 0:w]
    base = 0.3 + 0.4 * (x / w)[..., None] * np.array([1.0, 0.8, 0.6])
    return base + 0.1 * (y / h)[..., None]


def settings(**changes):
    return settings_mod.resolve(preset="preview", **{"max_spp": 64, **changes})


def live_warnings(caught):
    return [str(w.message) for w in caught if issubclass(w.category, LiveViewWarning)]


class PacedRenderer(FakeRenderer):
    """Waits, before each pass after the first, until the viewer has the previous pass's frame:
    then every pass is sent (no frame is replaced by a newer one), whatever the machine's load."""

    def __init__(self, *args, server, **kwargs):
        super().__init__(*args, **kwargs)
        self.server = server
        self.frames_needed = 0

    def render_pass(self, spp, seed):
        need = self.frames_needed
        assert self.server.wait_for(lambda s: _rgb_updates(s) >= need), "a frame never arrived"
        self.frames_needed += self._tiles()
        return super().render_pass(spp, seed)

    def _tiles(self):
        return -(-self.height // 128) * -(-self.width // 128)


def _rgb_updates(server):
    return sum(1 for p in server.packets if p["type"] == "update" and p["channels"] == RGB)


# -- addresses ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, expected",
    [
        ("127.0.0.1:14158", ("127.0.0.1", 14158)),
        ("localhost", ("localhost", 14158)),
        (":9000", ("127.0.0.1", 9000)),
        ("render-box.lan:1", ("render-box.lan", 1)),
        ("[::1]:14159", ("::1", 14159)),
        ("[::1]", ("::1", 14158)),
        ("  localhost:80 ", ("localhost", 80)),
    ],
)
def test_addresses_parse(text, expected):
    assert parse_address(text) == expected


@pytest.mark.parametrize(
    "text, message",
    [
        ("localhost:99999", "outside 1-65535"),
        ("localhost:0", "outside 1-65535"),
        ("localhost:http", "not a number"),
        ("a b:14158", "no valid host name"),
        ("fe80::1:14158", "in brackets"),
        ("[::1:14158", "unclosed"),
        ("[nope]:14158", "no IPv6 address"),
        ("", "is empty"),
    ],
)
def test_bad_addresses_say_what_is_wrong(text, message):
    with pytest.raises(ValueError, match=message):
        parse_address(text)


def test_the_setting_checks_its_address_and_leaves_the_hashes_alone():
    with pytest.raises(ValueError, match="tev address 'x:70000'"):
        settings_mod.resolve(tev="x:70000")
    off, on = settings_mod.resolve(), settings_mod.resolve(tev=DEFAULT_ADDRESS)
    assert on.tev == DEFAULT_ADDRESS and off.tev == ""
    # Watching a render changes nothing it computes: a checkpoint made without the view resumes.
    assert on.sampling_hash() == off.sampling_hash()


def test_a_batch_job_with_tev_is_the_same_job():
    from progressive.batch.jobs import Job

    job = Job(name="a", scene=str(SCENE), output="a.exr", preset="draft")
    watched = Job(
        name="a",
        scene=str(SCENE),
        output="a.exr",
        preset="draft",
        overrides=(("tev", DEFAULT_ADDRESS),),
    )
    assert watched.settings().tev == DEFAULT_ADDRESS
    assert watched.settings_hash() == job.settings_hash()


# -- the protocol ----------------------------------------------------------------------------------


def test_a_connection_sends_what_tev_decodes():
    pixels = np.random.default_rng(3).random((300, 260, 3)).astype(np.float32)
    with TevServer() as server:
        conn = TevConnection("127.0.0.1", server.port)
        conn.connect()
        conn.create_image("img", width=260, height=300, channels=RGB + ["extra.Y"])
        conn.update_image("img", pixels, RGB)
        conn.update_image("img", pixels[:100, :50, 0], ["extra.Y"], x=10, y=20)
        conn.close()
        tiles = 3 * 3 + 1
        assert server.wait_for(lambda s: len(s.packets) == 1 + tiles)
        assert server.errors == []
        create = server.packets[0]
        assert create == {
            "type": "create",
            "grab_focus": True,
            "name": "img",
            "width": 260,
            "height": 300,
            "channels": RGB + ["extra.Y"],
        }
        # Rectangles of at most 128 pixels, never asking tev to take focus again.
        assert all(
            p["width"] <= 128 and p["height"] <= 128 and not p["grab_focus"]
            for p in server.packets[1:]
        )
        np.testing.assert_array_equal(server.image("img", RGB), pixels)
        extra = server.image("img", ["extra.Y"])[..., 0]
        np.testing.assert_array_equal(extra[20:120, 10:60], pixels[:100, :50, 0])
        assert not extra[:20].any() and not extra[:, :10].any()


def test_the_decoder_refuses_a_packet_whose_length_lies():
    packet = bytearray(b"\x00\x00\x00\x00\x02img\x00")
    packet[:4] = (len(packet) + 1).to_bytes(4, "little")
    with pytest.raises(ValueError, match="length field"):
        decode(bytes(packet))


# -- a render, watched -------------------------------------------------------------------------------


def test_every_pass_is_shown_in_place_and_the_last_is_the_result():
    frames = []
    with TevServer() as server:
        renderer = PacedRenderer(clean_image(), sigma=0.3, server=server)
        result = run(
            renderer,
            settings(tev=server.address, max_spp=32),
            seed=5,
            live_name="out/box.exr",
            on_pass=lambda record, frame, t: frames.append(frame.copy()),
        )
        assert server.errors == []
        creates = [p for p in server.packets if p["type"] == "create"]
        assert creates == [
            {
                "type": "create",
                "grab_focus": True,
                "name": "out/box.exr",
                "width": 56,
                "height": 40,
                "channels": RGB + [MAP],
            }
        ]
        # One image updated in place: a frame for every pass, then the final one (which may
        # replace the last pass's, its twin, before that was sent: the newest frame wins).
        n = len(result.passes)
        assert n >= 3
        assert server.wait_for(lambda s: _rgb_updates(s) >= n)
        assert _rgb_updates(server) in (n, n + 1)
        np.testing.assert_array_equal(server.settle("out/box.exr", RGB, result.image), result.image)
        t = result.settings.tile_px
        expected = np.kron(result.tile_errors, np.ones((t, t)))[:40, :56, None]
        shown = server.settle("out/box.exr", [MAP], expected, rtol=1e-6)
        np.testing.assert_allclose(shown, expected, rtol=1e-6)
        assert shown.max() > 0
    assert len(frames) == len(result.passes)


def test_the_frames_sent_are_the_frames_rendered():
    seen = []

    class Recording(PacedRenderer):
        def render_pass(self, spp, seed):
            out = super().render_pass(spp, seed)  # waits until the last frame is there
            if self.frames_needed > self._tiles():
                seen.append(self.server.image("box", RGB).copy())
            return out

    frames = []
    with TevServer() as server:
        renderer = Recording(clean_image(), sigma=0.3, server=server)
        run(
            renderer,
            settings(tev=server.address, max_spp=32, schedule="doubling"),
            seed=2,
            live_name="box",
            on_pass=lambda record, frame, t: frames.append(frame.copy()),
        )
    assert len(seen) == len(frames) - 1 >= 2
    for got, frame in zip(seen, frames):
        np.testing.assert_array_equal(got, frame)


def test_a_watched_render_is_the_same_render():
    plain = progressive.render_renderer(
        FakeRenderer(clean_image(), sigma=0.3), seed=4, overrides=dict(max_spp=64)
    )
    with TevServer() as server:
        watched = progressive.render_renderer(
            FakeRenderer(clean_image(), sigma=0.3),
            seed=4,
            overrides=dict(max_spp=64, tev=server.address),
        )
    np.testing.assert_array_equal(watched.image, plain.image)
    # The same passes (their seconds aside) and the same estimate.
    assert [(p.spp_total, p.pass_spp, p.estimated_error) for p in watched.passes] == [
        (p.spp_total, p.pass_spp, p.estimated_error) for p in plain.passes
    ]
    assert watched.estimated_error == plain.estimated_error


def test_the_adaptive_loop_shows_its_region_estimates():
    with TevServer() as server:
        renderer = FakeRenderer(
            clean_image(64, 64),
            sigma=np.where(np.arange(64)[None, :] < 32, 0.6, 0.05) * np.ones((64, 1)),
        )
        result = run(
            renderer,
            settings(tev=server.address, adaptive=True, max_spp=256),
            seed=1,
            live_name="adaptive",
        )
        expected = np.kron(result.tile_errors, np.ones((16, 16)))[..., None]
        shown = server.settle("adaptive", [MAP], expected, rtol=1e-6)
        assert server.errors == []
    np.testing.assert_allclose(shown, expected, rtol=1e-6)


def test_no_viewer_is_one_warning_and_the_same_render():
    plain = progressive.render_renderer(
        FakeRenderer(clean_image(), sigma=0.3), seed=4, overrides=dict(max_spp=64)
    )
    address = f"127.0.0.1:{free_port()}"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        watched = progressive.render_renderer(
            FakeRenderer(clean_image(), sigma=0.3), seed=4, overrides=dict(max_spp=64, tev=address)
        )
    messages = live_warnings(caught)
    assert len(messages) == 1, messages
    assert f"no tev at {address}" in messages[0] and "the render goes on" in messages[0]
    np.testing.assert_array_equal(watched.image, plain.image)
    assert watched.spp == plain.spp and watched.stop_reason == plain.stop_reason


def test_a_viewer_that_quits_mid_render_is_one_warning_and_the_same_render():
    # Passes of 8 spp to 256 at most, held to a strict target: many passes.
    many = dict(max_spp=256, schedule="fixed", increment_spp=8, threshold=1.0, unit="visibility")
    plain = progressive.render_renderer(
        FakeRenderer(clean_image(), sigma=0.3), seed=6, overrides=many
    )

    class QuitsAfterTwo(PacedRenderer):
        def render_pass(self, spp, seed):
            if self.server.hung_up:  # nothing more will arrive: do not wait for it
                return FakeRenderer.render_pass(self, spp, seed)
            return super().render_pass(spp, seed)

    with TevServer(hang_up_after=3) as server:  # the create and two frames
        renderer = QuitsAfterTwo(clean_image(), sigma=0.3, server=server)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            watched = progressive.render_renderer(
                renderer, seed=6, overrides=dict(many, tev=server.address)
            )
    messages = live_warnings(caught)
    assert len(messages) == 1, messages
    assert f"tev at {server.address} went away after" in messages[0], messages[0]
    assert len(watched.passes) > 3  # the render went on well past the viewer
    np.testing.assert_array_equal(watched.image, plain.image)
    assert watched.spp == plain.spp


def test_a_viewer_started_later_picks_the_render_up(monkeypatch):
    monkeypatch.setattr(_view, "RETRY_S", 0.0)
    port = free_port()
    started = {}
    # The viewer starts only once the view has found it missing (whatever the machine's load:
    # a render whose first passes are quick would otherwise reach the third pass first).
    missed = threading.Event()
    lost = _view.LiveView._lost

    def lost_and_seen(self, exc):
        lost(self, exc)
        missed.set()

    monkeypatch.setattr(_view.LiveView, "_lost", lost_and_seen)

    class StartsTev(FakeRenderer):
        calls_made = 0

        def render_pass(self, spp, seed):
            self.calls_made += 1
            if self.calls_made == 3:
                assert missed.wait(30), "the view never tried to reach the viewer"
                started["server"] = TevServer(port)
            return super().render_pass(spp, seed)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = run(
            StartsTev(clean_image(), sigma=0.3),
            settings(tev=f"127.0.0.1:{port}", max_spp=128, schedule="fixed", increment_spp=4),
            seed=3,
            live_name="late",
        )
    server = started["server"]
    try:
        assert len(live_warnings(caught)) == 1
        np.testing.assert_array_equal(server.settle("late", RGB, result.image), result.image)
    finally:
        server.stop()


def test_a_stalled_viewer_never_holds_the_render_up():
    # Accepts, then never reads: tev hung. The sends time out on the view's thread only.
    listener = socket.create_server(("127.0.0.1", 0))
    port = listener.getsockname()[1]
    accepted = []
    threading.Thread(target=lambda: accepted.append(listener.accept()), daemon=True).start()
    big = np.full((512, 512, 3), 0.5)
    view = LiveView(
        f"127.0.0.1:{port}",
        "stalled",
        width=512,
        height=512,
        channels=3,
        map_name=MAP,
        tile_px=16,
        connection=lambda h, p: TevConnection(h, p, timeout_s=0.2),
    )
    try:
        t0 = time.monotonic()
        for _ in range(20):
            view.show(big)
        show_s = time.monotonic() - t0
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            view.close(flush_s=5.0)
        messages = live_warnings(caught)
        assert len(messages) == 1 and "went away after 0 frames (timed out)" in messages[0]
        assert show_s < 5.0  # 20 copies of a 3 MB frame; never a wait on the viewer
        assert view.dropped > 0
    finally:
        listener.close()
        for conn, _ in accepted:
            conn.close()


def test_the_view_keeps_its_own_copy_of_the_frame():
    frame = np.full((20, 30, 3), 0.25, np.float32)
    with TevServer() as server:
        view = LiveView(
            server.address, "copy", width=30, height=20, channels=3, map_name=MAP, tile_px=16
        )
        view.show(frame)
        frame[:] = 9.0  # the loop may reuse its buffer
        view.close()
        expected = np.full((20, 30, 3), 0.25)
        np.testing.assert_array_equal(server.settle("copy", RGB, expected), expected)
        assert _rgb_updates(server) == 1


def test_a_failing_region_map_stops_the_view_not_the_render():
    def broken():
        raise ValueError("no regions today")

    with TevServer() as server:
        view = LiveView(
            server.address, "broken", width=30, height=20, channels=3, map_name=MAP, tile_px=16
        )
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            view.show(np.zeros((20, 30, 3)), broken)
            view.close()
    messages = live_warnings(caught)
    assert messages == ["live view stopped: no regions today; the render goes on without it"]


def test_a_luminance_frame_is_one_channel():
    with TevServer() as server:
        view = LiveView(
            server.address, "grey", width=8, height=4, channels=1, map_name=MAP, tile_px=4
        )
        view.show(np.full((4, 8, 1), 0.5), np.array([[1.0, 2.0]]))
        view.close()
        expected = np.repeat([[1.0] * 4 + [2.0] * 4], 4, axis=0)[..., None]
        np.testing.assert_array_equal(server.settle("grey", [MAP], expected), expected)
        assert server.packets[0]["channels"] == ["Y", MAP]


# -- the command and the plugin --------------------------------------------------------------------


def test_cli_bad_address_fails_before_rendering(tmp_path):
    out = tmp_path / "x.exr"
    proc = subprocess.run(
        [*CLI, "render", str(SCENE), "-o", str(out), "--tev", "localhost:99999"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    one_line_error(proc, "tev address 'localhost:99999' has port 99999, outside 1-65535")
    assert not list(tmp_path.iterdir())
    assert "mitsuba" not in proc.stderr.lower()


def test_cli_sends_the_render_to_tev_named_after_the_output(tmp_path):
    from metric_core import read_image

    out = tmp_path / "small.exr"
    with TevServer() as server:
        proc = subprocess.run(
            [
                *CLI,
                "render",
                str(SCENE),
                "-o",
                str(out),
                "--preset",
                "draft",
                "--max-spp",
                "16",
                "-q",
                "--tev",
                server.address,
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr
        assert "warning" not in proc.stderr
        image = read_image(out)
        np.testing.assert_array_equal(server.settle(str(out), RGB, image), image)
        assert server.errors == []
        create = next(p for p in server.packets if p["type"] == "create")
        assert create["name"] == str(out) and create["channels"] == RGB + [MAP]
        assert (create["width"], create["height"]) == (48, 32)


def test_cli_without_a_viewer_warns_once_and_writes_the_render(tmp_path):
    out = tmp_path / "small.exr"
    port = free_port()
    proc = subprocess.run(
        [
            *CLI,
            "render",
            str(SCENE),
            "-o",
            str(out),
            "--preset",
            "draft",
            "--max-spp",
            "8",
            "-q",
            "--tev",
            f"127.0.0.1:{port}",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    warning_lines = [ln for ln in proc.stderr.splitlines() if "warning" in ln]
    assert warning_lines == [
        f"progressive render: warning: live view: no tev at "
        f"127.0.0.1:{port} (Connection refused); the render goes on, and "
        "shows there once tev runs"
    ], proc.stderr
    assert out.is_file()


def test_cli_tev_flag_alone_is_the_default_address_and_spares_the_scene():
    from progressive.cli import build_parser
    from progressive.cli.render import _scene_after_tev

    args = build_parser().parse_args(["render", "--tev"])
    assert args.tev == DEFAULT_ADDRESS
    args = build_parser().parse_args(["render", "--tev", str(SCENE)])
    _scene_after_tev(args)  # `--tev scene.xml` meant the scene
    assert (args.scene, args.tev) == (str(SCENE), DEFAULT_ADDRESS)


@pytest.mark.slow
def test_the_plugin_takes_a_tev_parameter():
    from progressive import mitsuba as adapter

    adapter.select_variant("auto")
    mi = adapter.mitsuba_module()
    with TevServer() as server:
        scene = mi.load_file(str(SCENE))
        integrator = mi.load_dict(
            {"type": "perceptual", "preset": "draft", "max_spp": 8, "tev": server.address}
        )
        image = np.asarray(mi.render(scene, integrator=integrator))[..., :3]
        np.testing.assert_array_equal(server.settle("mi.render", RGB, image), image)


def test_the_plugin_refuses_a_bad_tev_parameter_when_the_scene_loads():
    from progressive import mitsuba as adapter

    adapter.select_variant("auto")
    mi = adapter.mitsuba_module()
    with pytest.raises(Exception, match="tev address 'nope:0'"):
        mi.load_dict({"type": "perceptual", "tev": "nope:0"})


@pytest.mark.slow
def test_a_batch_shows_each_job_under_its_output_and_a_rerun_without_tev_skips(tmp_path):
    pytest.importorskip("distributed", reason="needs the [batch] extra")
    from progressive import batch

    group = {
        "scenes": [str(SCENE)],
        "seeds": [0, 1],
        "max_spp": 8,
        "output": "out/{seed}.exr",
        "preset": "draft",
    }
    with TevServer() as server:
        jobs = batch.expand_jobs({**group, "tev": server.address}, base_dir=tmp_path)
        first = batch.run_batch(jobs, workers=0, progress=False)
        assert [j.status for j in first.jobs] == ["done", "done"]
        assert server.wait_for(lambda s: {j.output for j in jobs} <= set(s.images))
        assert server.errors == []
    again = batch.run_batch(batch.expand_jobs(group, base_dir=tmp_path), workers=0, progress=False)
    assert [j.status for j in again.jobs] == ["skipped", "skipped"]
