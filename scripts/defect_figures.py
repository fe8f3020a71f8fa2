"""Draw every damage scenario of the hexapod into docs/figures/defects_<scenario>.png (for docs/defects.md)."""

from __future__ import annotations

import sys
from pathlib import Path

from gaitlab.defects.scenarios import SCENARIOS
from gaitlab.engine.damage import build_defects, parse_defect
from gaitlab.engine.registry import get_registry
from gaitlab.robots import hexapod
from gaitlab.robots.diagram import draw_robot

EXTRA = {
    "lock-free-weak": ["lock-joint:leg=0,joint=femur,angle=0.3", "free-joint:leg=4,joint=tibia",
                       "weak-motor:leg=2,factor=0.3", "friction:leg=5,factor=0.2"],
}


def main(out: str = "docs/figures") -> None:
    registry = get_registry()
    robot = hexapod()
    Path(out).mkdir(parents=True, exist_ok=True)
    cases = {name: list(s.defects) for name, s in SCENARIOS.items()}
    cases.update({k: [parse_defect(x) for x in v] for k, v in EXTRA.items()})
    for name, specs in cases.items():
        d = build_defects(specs, robot, registry)
        fig = draw_robot(d.robot, reference=robot, title=f"{name}: {d.describe()}")
        path = Path(out) / f"defects_{name}.png"
        fig.savefig(path, dpi=90)
        print(path)


if __name__ == "__main__":
    main(*sys.argv[1:])
