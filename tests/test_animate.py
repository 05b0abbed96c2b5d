"""Tests of ``swarmpc animate`` (swarmpc.framework.analysis.animation,
swarmpc.commands.animate_cmd).

One real result directory is made per module: the paper scenario cut to 3 s (6 steps, 7
samples) through ``simulate`` and ``write_results`` (no figures). The reconstructed horizon is
checked against a roll-out of eq. 3 written out here.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")
from PIL import Image  # noqa: E402  (Pillow ships with matplotlib)

from swarmpc.cli import main  # noqa: E402
from swarmpc.framework.analysis import animation  # noqa: E402
from swarmpc.framework.analysis.animation import (  # noqa: E402
    DPI,
    FIGSIZE,
    animate,
    predicted_horizons,
    resolve_format,
)
from swarmpc.framework.analysis.figures import load_result  # noqa: E402
from swarmpc.framework.core.errors import ConfigurationError  # noqa: E402
from swarmpc.framework.io.scenario import load_scenario  # noqa: E402

DURATION_S = 3.0
TITLE_ROWS = 30  # pixel rows of the "t = ... s" title, left out when comparing frames


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A result directory of a real closed-loop run (paper scenario, first 3 s)."""
    from swarmpc.framework.analysis.results import write_results
    from swarmpc.framework.control.simulator import simulate

    sc = load_scenario(None, [f"scenario.duration_s={DURATION_S}"])
    out = tmp_path_factory.mktemp("run")
    write_results(simulate(sc), out)
    return out


@pytest.fixture(scope="module")
def n_samples(run_dir: Path) -> int:
    sc = load_scenario(run_dir / "scenario.toml")
    return sc.n_steps + 1


def _frames(path: Path) -> list[np.ndarray]:
    with Image.open(path) as im:
        out = []
        for i in range(im.n_frames):
            im.seek(i)
            out.append(np.asarray(im.convert("RGB"), dtype=int))
    return out


@pytest.mark.parametrize("every", [1, 2])
def test_gif_of_a_simulated_run(run_dir: Path, n_samples: int, tmp_path: Path, every: int) -> None:
    path = animate(run_dir, tmp_path / "a.gif", "gif", fps=5, every=every)
    assert path == tmp_path / "a.gif" and path.is_file()
    with Image.open(path) as im:
        assert im.format == "GIF"
        assert im.n_frames == math.ceil(n_samples / every)
        assert im.size == (round(FIGSIZE[0] * DPI), round(FIGSIZE[1] * DPI))
        assert im.info["duration"] == 200  # ms per frame at 5 fps
    frames = _frames(path)
    # below the title, the last frame differs from the first: the UAVs moved (the palette
    # quantisation alone changes a pixel by far less than 150 of 765)
    moved = np.abs(frames[-1][TITLE_ROWS:] - frames[0][TITLE_ROWS:]).sum(axis=-1) > 150
    assert moved.sum() > 20
    assert not list(tmp_path.glob(".*partial*"))  # the partial file was renamed


def test_cli_writes_default_file_and_prints_its_path(
    run_dir: Path, n_samples: int, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["animate", str(run_dir), "--format", "gif", "--every", "3"])
    out = capsys.readouterr().out
    assert code == 0
    assert out == f"{run_dir / 'flight.gif'}\n"
    with Image.open(run_dir / "flight.gif") as im:
        assert im.n_frames == math.ceil(n_samples / 3)


def _eq3_rollout(x0: np.ndarray, u: np.ndarray, n: int, model, tau: float) -> np.ndarray:
    """Eq. 3 written out, command held: positions (n + 1, 3) of x, y, z."""
    x, y, v, psi, z, lam = x0
    v_c, psi_c, z_c = u
    out = [(x, y, z)]
    for _ in range(n):
        x, y, v, psi, z, lam = (
            x + v * tau * math.sin(psi),
            y + v * tau * math.cos(psi),
            v + (v_c - v) * tau / model.beta_v,
            psi + (psi_c - psi) * tau / model.beta_psi,
            z + lam * tau,
            lam + (z_c - z) * tau / model.beta_z - lam * tau / model.beta_lambda,
        )
        out.append((x, y, z))
    return np.array(out)


def test_horizon_is_the_applied_command_held_through_eq3(run_dir: Path) -> None:
    result = load_result(run_dir)
    sc = load_scenario(run_dir / "scenario.toml")
    pred = predicted_horizons(result, sc.model, sc.dt)
    n_uav, n_t = len(result.uavs), len(result.uavs[0].t)
    h_max = max(sc.mpc.horizon_long, sc.mpc.horizon_short)
    assert pred.shape == (n_uav, n_t, h_max + 1, 3)
    for i, k in ((0, 0), (2, 3), (5, n_t - 2)):
        tr = result.uavs[i]
        n_p = int(tr["horizon"][k])
        x0 = np.array([tr[c][k] for c in ("x", "y", "v", "psi", "z", "lambda")])
        u = np.array([tr[c][k] for c in ("v_cmd", "psi_cmd", "z_cmd")])
        expected = _eq3_rollout(x0, u, n_p, sc.model, sc.dt)
        np.testing.assert_allclose(pred[i, k, : n_p + 1], expected, rtol=0, atol=1e-9)
        assert np.isnan(pred[i, k, n_p + 1 :]).all()
        # one step ahead, the held command is the applied one: the recorded next position
        recorded = [tr["x"][k + 1], tr["y"][k + 1], tr["z"][k + 1]]
        np.testing.assert_allclose(pred[i, k, 1], recorded, rtol=0, atol=1e-9)
    # the last sample has no command: only the position itself
    assert np.isfinite(pred[:, -1, 0]).all() and np.isnan(pred[:, -1, 1:]).all()


@pytest.fixture
def no_ffmpeg(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(animation.shutil, "which", lambda name: None)


@pytest.mark.parametrize(
    ("options", "option", "allowed"),
    [
        (["--fps", "0"], "--fps", "1..60"),
        (["--fps", "61"], "--fps", "1..60"),
        (["--every", "0"], "--every", ">= 1"),
        (["--format", "mp4"], "--format", "ffmpeg"),
        (["--out", "x.mp4", "--format", "gif"], "--out", ".gif"),
        (["--out", "no/such/dir/a.gif"], "--out", "does not exist"),
    ],
)
def test_bad_option_is_one_line_naming_it(
    run_dir: Path,
    capsys: pytest.CaptureFixture[str],
    no_ffmpeg: None,
    options: list[str],
    option: str,
    allowed: str,
) -> None:
    before = sorted(p.name for p in run_dir.iterdir())
    assert main(["animate", str(run_dir), *options]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("swarmpc: error: ")
    assert option in err and allowed in err
    assert sorted(p.name for p in run_dir.iterdir()) == before  # nothing written


def test_directory_without_trajectory_is_refused(
    run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    shutil.copy(run_dir / "scenario.toml", tmp_path / "scenario.toml")
    assert main(["animate", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no trajectory.csv" in err and str(tmp_path) in err
    assert main(["animate", str(tmp_path / "missing")]) == 2
    assert "no such directory" in capsys.readouterr().err


def test_auto_format_follows_ffmpeg_and_the_suffix(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(animation.shutil, "which", lambda name: None)
    assert resolve_format("auto") == "gif"
    assert resolve_format("auto", "clip.gif") == "gif"
    with pytest.raises(ConfigurationError, match="--format: mp4 needs ffmpeg"):
        resolve_format("auto", "clip.mp4")
    monkeypatch.setattr(animation.shutil, "which", lambda name: "/usr/bin/ffmpeg")
    assert resolve_format("auto") == "mp4"
    assert resolve_format("auto", "clip.gif") == "gif"
    assert resolve_format("mp4", "clip.mp4") == "mp4"
