"""The flat module paths of ``swarmpc.framework`` from before the rooms still import, and each
is the module of its room itself (the same object, not a copy); objects pickle under the
rooms' paths, and a pickle naming an old path loads the same class (swarmpc.framework)."""

from __future__ import annotations

import importlib
import json
import pickle
import subprocess
import sys

import pytest

import swarmpc.framework
from swarmpc.framework.mission.faults import FaultSettings

#: every flat module of before -> its module now (written out here, not read from ALIASES)
OLD = {
    "animation": "analysis.animation",
    "columns": "analysis.columns",
    "compile_cache": "core.compile_cache",
    "contracts": "plugins.contracts",
    "controller": "control.controller",
    "courses": "io.courses",
    "errors": "core.errors",
    "examples": "plugins.contract_instances",
    "faults": "mission.faults",
    "figures": "analysis.figures",
    "formation": "mission.formation",
    "generator": "io.generator",
    "geometry": "core.geometry",
    "kernel": "core.kernel",
    "lazy": "core.lazy",
    "leader": "mission.leader",
    "mathops": "core.mathops",
    "metrics": "analysis.metrics",
    "priority": "control.priority",
    "problem": "core.problem",
    "protocols": "core.protocols",
    "registry": "core.registry",
    "results": "analysis.results",
    "scenario": "io.scenario",
    "settings": "core.settings",
    "simulator": "control.simulator",
    "uav_controller": "control.uav_controller",
    "verify": "analysis.verify",
    "workspace": "mission.workspace",
}
#: the submodules of the old package ``swarmpc.framework.courses``
COURSES = ("base", "layout", "placed", "structures")


def test_the_alias_table_is_every_old_path():
    assert swarmpc.framework.ALIASES == OLD


@pytest.mark.parametrize(("old", "new"), sorted(OLD.items()))
def test_an_old_path_is_the_module_of_its_room(old, new):
    mod = importlib.import_module(f"swarmpc.framework.{new}")
    assert importlib.import_module(f"swarmpc.framework.{old}") is mod
    assert sys.modules[f"swarmpc.framework.{old}"] is mod
    assert getattr(swarmpc.framework, old) is mod
    assert mod.__name__ == mod.__spec__.name == f"swarmpc.framework.{new}"


@pytest.mark.parametrize("name", COURSES)
def test_a_submodule_of_an_old_package_is_the_module_of_its_room(name):
    mod = importlib.import_module(f"swarmpc.framework.io.courses.{name}")
    assert importlib.import_module(f"swarmpc.framework.courses.{name}") is mod
    assert mod.__name__ == f"swarmpc.framework.io.courses.{name}"


def test_every_import_form_of_an_old_path_in_a_fresh_process():
    code = """
import json, sys
import swarmpc.framework
light = sorted(m for m in sys.modules if m.startswith("swarmpc.framework."))
import swarmpc.framework.faults
from swarmpc.framework.faults import FaultSettings
from swarmpc.framework import registry
from swarmpc.framework.courses.layout import set_field
import swarmpc.framework.courses.layout as layout
import swarmpc.framework.mission.faults as faults
import swarmpc.framework.io.courses.layout as new_layout
import swarmpc.framework.core.registry as new_registry
fw = swarmpc.framework
print(json.dumps({
    "light": light,
    "faults": fw.faults is faults and FaultSettings is faults.FaultSettings,
    "registry": registry is new_registry,
    "layout": layout is new_layout and set_field is new_layout.set_field,
    "attribute": fw.uav_controller.UAVController is fw.control.uav_controller.UAVController,
}))
"""
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    # importing swarmpc.framework imports none of its modules (but the errors, which swarmpc's
    # __init__ imports); every form names the same object
    assert json.loads(out) == {
        "light": ["swarmpc.framework.core", "swarmpc.framework.core.errors"],
        "faults": True,
        "registry": True,
        "layout": True,
        "attribute": True,
    }


def test_objects_pickle_under_the_rooms_paths():
    data = pickle.dumps(FaultSettings(packet_loss=0.25))
    assert b"swarmpc.framework.mission.faults" in data
    assert pickle.loads(data) == FaultSettings(packet_loss=0.25)
    # a pickle written before the rooms names the old path: it loads the same class
    assert pickle.loads(b"cswarmpc.framework.faults\nFaultSettings\n.") is FaultSettings


def test_a_name_outside_the_table_is_not_an_alias():
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("swarmpc.framework.no_such_module")
    with pytest.raises(AttributeError, match="no_such_module"):
        _ = swarmpc.framework.no_such_module
