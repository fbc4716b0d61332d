"""A small gait palette: sweep step length and cost, then query the library like a movement analyst."""

from gaitopt.library.store import Library
from gaitopt.sweeps.pipeline import Grid, sweep

grid = Grid(step_length=(0.3, 0.4, 0.5, 0.6), cost=("effort", "swing-velocity"))
report = sweep(grid, "palette.sqlite", executor="serial")
print(report.to_dict())

library = Library("palette.sqlite")
for entry in library.query(success=True, order_by="step_length"):
    m = entry.metrics
    print(
        f"TL {entry.spec.step_length:.2f} {entry.spec.cost_name:<15} branch {entry.branch}  "
        f"T {m['step_time']:.2f} s  reversals {m['swing_reversals']:.0f}  "
        f"peak foot {m['swing_peak_height']:.3f} m"
    )
library.export("palette.csv")
