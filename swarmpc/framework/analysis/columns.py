"""The columns of a result directory's CSV files, shared by the writer
(:mod:`swarmpc.framework.analysis.results`) and the readers (figures, verify, animation).

``trajectory.csv`` has ``t, uav``, the model's state names (position first,
:func:`state_column_order`), its control names, then :data:`RECORD_COLUMNS`; ``leader.csv``
has :data:`LEADER_COLUMNS` (the virtual leader's own layout, whatever the UAVs' model).
"""

from __future__ import annotations

from typing import Any

#: columns after the state and control columns of ``trajectory.csv``
RECORD_COLUMNS = (
    "x_ref",
    "y_ref",
    "z_ref",
    "psi_ref",
    "horizon",
    "priority",
    "solver",
    "status",
    "safety",
    "cost",
    "violation",
    "solve_time_s",
)


def state_column_order(model: Any) -> tuple[int, ...]:
    """State indices in the column order of ``trajectory.csv``: the position (x, y, z) first,
    then the other states in the model's order (the paper's model: x, y, z, v, psi, lambda)."""
    pos = tuple(model.position_indices)
    return (*pos, *(i for i in range(len(model.state_names)) if i not in pos))


def trajectory_columns(model: Any) -> tuple[str, ...]:
    """Header of ``trajectory.csv`` for a motion model: ``t, uav``, the state names
    (:func:`state_column_order`), the control names, then :data:`RECORD_COLUMNS`."""
    names = tuple(model.state_names)
    states = tuple(names[i] for i in state_column_order(model))
    return ("t", "uav", *states, *model.control_names, *RECORD_COLUMNS)


#: ``trajectory.csv`` of the paper's model (eq. 3: x, y, z, v, psi, lambda; v_cmd, psi_cmd, z_cmd)
TRAJECTORY_COLUMNS = (
    "t",
    "uav",
    "x",
    "y",
    "z",
    "v",
    "psi",
    "lambda",
    "v_cmd",
    "psi_cmd",
    "z_cmd",
    *RECORD_COLUMNS,
)
#: the columns every model's ``trajectory.csv`` has (the state and control columns depend on
#: the model)
COMMON_COLUMNS = ("t", "uav", "x", "y", "z", *RECORD_COLUMNS)
#: ``leader.csv``: the virtual leader's state [x, y, v, psi, z, lambda] in file order
LEADER_COLUMNS = ("t", "x", "y", "z", "v", "psi", "lambda")
