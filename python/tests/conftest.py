"""Shared by the tests: where the repository's files are, and the paper agent as a module."""

import importlib.util
import os
import pathlib
import sys

import pytest

PYTHON_DIR = pathlib.Path(__file__).resolve().parents[1]
REPO = PYTHON_DIR.parent
PAPER_AGENT = REPO / "examples" / "python" / "paper_agent.py"


def load_paper_agent():
    """examples/python/paper_agent.py as a module (it is a script, not part of the package)."""
    spec = importlib.util.spec_from_file_location("paper_agent", PAPER_AGENT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def paper_agent():
    return load_paper_agent()


class Cfg:
    """A stand-in for formation.Config with the controller's fields only."""

    def __init__(self, gain, velocity, axle_track, lookahead, max_wheel_speed, rate_hz=20.0):
        self.gain = gain
        self.velocity = velocity
        self.axle_track = axle_track
        self.lookahead = lookahead
        self.max_wheel_speed = max_wheel_speed
        self.rate_hz = rate_hz
        self.dt = 1.0 / rate_hz


#: The paper's Section 4 robots and law (scenarios/default.toml).
PAPER = Cfg(0.15, (0.25, 0.4330127018922193), 0.331, 0.1655, 0.7)


def bin_dir():
    """FORMATION_BIN_DIR if it holds built `launch`, `plant` and `agent`, else None."""
    d = os.environ.get("FORMATION_BIN_DIR")
    if not d:
        return None
    p = pathlib.Path(d)
    if all((p / name).is_file() and os.access(p / name, os.X_OK) for name in ("launch", "plant", "agent")):
        return p
    return None


sys.path.insert(0, str(PYTHON_DIR))  # the package without installing it
