"""The disk cache of compiled kernels: a second process loads what the first compiled, two
specialisations of one function keep apart, a changed plugin source or a corrupt entry is
rebuilt (never trusted), the switch turns it off, and ``swarmpc cache`` reports and clears it.

Every check runs in fresh processes (the in-process cache would hide the disk)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from swarmpc.cli import main

HELPER = """
from swarmpc.framework.core.mathops import sqrt

K = 0.0


def scaled(x):
    return K * sqrt(x){tail}
"""

SCRIPT = """
import json, sys
sys.path.insert(0, sys.argv[1])
import cache_helper
from swarmpc.framework.core.mathops import specialise
out = {}
for k in (2.0, 3.0):
    f = specialise(cache_helper.scaled, "numba", {"K": k})
    value = f(16.0)
    out[str(k)] = [value, sum(f.stats.cache_hits.values()), sum(f.stats.cache_misses.values())]
print(json.dumps(out))
"""


def _run(tmp: Path, cache: Path, tail: str = "", **env: str) -> dict:
    (tmp / "cache_helper.py").write_text(HELPER.format(tail=tail))
    environ = {k: v for k, v in os.environ.items() if k != "SWARMPC_CACHE"}
    environ.update(SWARMPC_CACHE_DIR=str(cache), **env)
    proc = subprocess.run(
        [sys.executable, "-c", SCRIPT, str(tmp)],
        capture_output=True,
        text=True,
        env=environ,
        check=True,
        timeout=300,
    )
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _entries(cache: Path) -> list[Path]:
    return sorted(cache.rglob("*.nbc"))


def test_second_process_loads_each_specialisation_from_disk(tmp_path):
    cache = tmp_path / "cache"
    first = _run(tmp_path, cache)
    assert first == {"2.0": [8.0, 0, 1], "3.0": [12.0, 0, 1]}  # compiled, one entry each
    assert len(_entries(cache)) == 2
    second = _run(tmp_path, cache)
    # loaded (hit, no compile) and each kept its own bound constant
    assert second == {"2.0": [8.0, 1, 0], "3.0": [12.0, 1, 0]}


def test_changed_plugin_source_is_recompiled_not_trusted(tmp_path):
    cache = tmp_path / "cache"
    _run(tmp_path, cache)
    changed = _run(tmp_path, cache, tail=" + 1.0")
    assert changed == {"2.0": [9.0, 0, 1], "3.0": [13.0, 0, 1]}
    assert _run(tmp_path, cache, tail=" + 1.0") == {"2.0": [9.0, 1, 0], "3.0": [13.0, 1, 0]}


def test_corrupt_entry_is_rebuilt(tmp_path):
    cache = tmp_path / "cache"
    _run(tmp_path, cache)
    for f in _entries(cache):
        f.write_bytes(b"not a compiled kernel")
    for f in sorted(cache.rglob("*.nbi"))[:1]:
        f.write_bytes(b"\x80garbage")
    rebuilt = _run(tmp_path, cache)
    assert rebuilt == {"2.0": [8.0, 0, 1], "3.0": [12.0, 0, 1]}
    assert _run(tmp_path, cache) == {"2.0": [8.0, 1, 0], "3.0": [12.0, 1, 0]}


def test_switched_off_writes_nothing(tmp_path):
    cache = tmp_path / "cache"
    off = _run(tmp_path, cache, SWARMPC_CACHE="off")
    assert [off["2.0"][:2], off["3.0"][:2]] == [[8.0, 0], [12.0, 0]]
    assert _entries(cache) == []
    assert _run(tmp_path, cache, SWARMPC_CACHE="off")["2.0"][:2] == [8.0, 0]  # still no hit


def test_unwritable_cache_directory_runs_on(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the cache directory should be")
    assert _run(tmp_path, blocker / "cache")["2.0"][0] == 8.0


def test_cache_info_and_clear(tmp_path, monkeypatch, capsys):
    cache = tmp_path / "cache"
    _run(tmp_path, cache)
    monkeypatch.setenv("SWARMPC_CACHE_DIR", str(cache))
    assert main(["cache", "info"]) == 0
    text = capsys.readouterr().out
    assert f"path: {cache}" in text
    assert "entries: 2 compiled kernels" in text
    assert main(["cache", "clear"]) == 0
    assert "removed 4 files" in capsys.readouterr().out
    assert _entries(cache) == []
    assert main(["cache", "info"]) == 0
    assert "entries: 0 compiled kernels" in capsys.readouterr().out


@pytest.mark.parametrize("argv", [["cache"], ["cache", "wipe"]])
def test_cache_command_usage_errors(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert "cache" in capsys.readouterr().err


def test_each_specialisation_names_its_compiled_symbols_apart(tmp_path, monkeypatch):
    # numba names a compiled function's symbols "<qualname>$<per-process counter>"; two
    # specialisations of one function compiled in two processes can get the same counter,
    # and a third process loading both from disk then linked calls of the second to the
    # first (a flight depended on what the process had flown before: a thin-wall course
    # drifted by 1e-8 at step 3 after a paper run, then chaotically). The name part must
    # tell specialisations apart, and stay the same for one specialisation.
    (tmp_path / "cache_helper.py").write_text(HELPER.format(tail=""))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("SWARMPC_CACHE", "off")
    import cache_helper

    from swarmpc.framework.core.mathops import specialise

    def name(k: float) -> str:
        f = specialise(cache_helper.scaled, "numba", {"K": k})
        assert f(16.0) == 4.0 * k
        (overload,) = f.overloads.values()
        return overload.fndesc.unique_name.split("$")[0]

    two, three = name(2.0), name(3.0)
    assert two != three
    assert two.startswith("scaled__") and three.startswith("scaled__")
    from swarmpc.framework.core import compile_cache

    ident, _ = compile_cache.specialisation_hashes(
        cache_helper.scaled, "numba", {"K": 2.0}, {"error_model": "numpy", "cache": False}
    )
    assert two == f"scaled__{ident[:16]}"  # from what it is: the same in every process
