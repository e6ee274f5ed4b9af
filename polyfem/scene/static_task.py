"""The static solve of a scene point (``run.mode = "static"``) as an ensemble task."""
from __future__ import annotations


class StaticTask:
    """The static solve of a point as an ensemble task (one "realization").

    ``run(index, seed)`` ignores the seed and returns ``static.tip_x``,
    ``static.tip_y`` (um), ``static.tip_rotation`` (rad), ``static.state``
    (all DOFs), ``static.load_steps`` and ``static.newton_iterations``.
    """

    def __init__(self, filament, tip_force, tip_moment, load_steps):
        self.filament = filament
        self.tip_force = tuple(float(f) for f in tip_force)
        self.tip_moment = float(tip_moment)
        self.load_steps = int(load_steps)

    def run(self, index, seed):
        from ..static import solve_static

        res = solve_static(self.filament, tip_force=self.tip_force, tip_moment=self.tip_moment,
                           load_steps=self.load_steps)
        x, y = res.tip_position
        return {"static.tip_x": float(x), "static.tip_y": float(y),
                "static.tip_rotation": res.tip_rotation, "static.state": res.state,
                "static.load_steps": int(len(res.load_factors)),
                "static.newton_iterations": int(sum(res.iterations))}

    def summarize(self, results) -> dict:
        r = results[0]
        return {"static": {"tip_position": [float(r["static.tip_x"]), float(r["static.tip_y"])],
                           "tip_rotation": float(r["static.tip_rotation"]),
                           "load_steps": int(r["static.load_steps"]),
                           "newton_iterations": int(r["static.newton_iterations"])}}
