"""Field simulator: TerraSentia-like raw logs (ROS 1 bags or the PAAD layout) with ground truth.

    python -m data_tools.simulate --preset tiny --seed 0 --format rosbag1 --out logs/

See docs/simulator.md.
"""

from .generate import generate, plan_logs
from .presets import PRESETS, get_preset

__all__ = ["PRESETS", "generate", "get_preset", "plan_logs"]
