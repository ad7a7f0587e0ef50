"""Output groups for per-group validation loss: arm joints, head/torso, walking."""

from __future__ import annotations

from xbg.spec.robot import RobotSpec

GROUPS = ("arms", "head_torso", "walk")


def output_groups(spec: RobotSpec) -> dict[str, list[int]]:
    """Indices into the target vector (``spec.target_names``) of each group."""
    groups: dict[str, list[int]] = {name: [] for name in GROUPS}
    for i, name in enumerate(spec.target_names):
        kind, _, joint = name.partition("/")
        if kind == "walk":
            groups["walk"].append(i)
        elif joint.startswith(("l_", "r_")):
            groups["arms"].append(i)
        else:
            groups["head_torso"].append(i)
    return groups
