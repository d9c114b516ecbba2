"""Write a robot's controller for the formation runtime in Python.

::

    import formation

    def control(s):
        # s.tick, s.time_s, s.robot_id, s.pose = (x, y, theta) of the axle mid-point,
        # s.neighbours = [(id, dx, dy, desired_distance_m), ...], s.frame, s.heading_rad,
        # s.config: gain, velocity, axle_track, lookahead, max_wheel_speed, rate_hz, dt
        return (v_left, v_right)  # m/s

    formation.run_agent(control)  # --id N --domain D from sys.argv

The process joins the run live in the domain over iceoryx2 shared memory exactly as the Rust
``agent`` does, and can stand in for it (``formation.agent`` says how). A simulator of one's own
can be the plant's model the same way: ``formation.run_model(make_step)`` (``formation.model``).
"""

from . import messages
from .agent import Config, Sensed, main, run_agent, sensed
from .model import ModelConfig, run_model

__all__ = ["Config", "ModelConfig", "Sensed", "main", "messages", "run_agent", "run_model", "sensed"]
__version__ = "0.1.0"
