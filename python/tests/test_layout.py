"""The message layouts: self-consistent, as the Rust #[repr(C)] types lay them out, and what
`python -m formation.layout` prints."""

import ctypes
import json
import subprocess
import sys

from formation import messages
from formation.layout import layout

from conftest import PYTHON_DIR

# size_of / align_of of the Rust types (x86_64 and aarch64 alike: f64 and u64 are 8-aligned),
# by hand from shared/src/messages/*.rs.
RUST_SIZES = {
    "Pose": 24,
    "WheelSpeeds": 16,
    "Neighbour": 32,
    "Sensing": 552,
    "WheelCommand": 56,
    "EdgeSpec": 16,
    "PlantConfig": 56,
    "ModelRequest": 280,
    "ModelRobot": 56,
    "ModelReply": 912,
    "SensingConfig": 56,
    "RunConfig": 2496,
    "Tick": 40,
    "RobotState": 112,
    "EdgeState": 24,
    "Frame": 13544,
}


def test_every_type_has_its_rust_size_and_alignment():
    got = layout()
    assert set(got) == set(RUST_SIZES)
    for name, size in RUST_SIZES.items():
        assert got[name]["size"] == size, name
        assert got[name]["align"] == 8, name


def test_fields_follow_each_other_without_overlap_and_fill_the_type():
    for name, t in layout().items():
        end = 0
        for field, f in t["fields"].items():
            assert f["offset"] >= end, f"{name}.{field} overlaps the field before it"
            end = f["offset"] + f["size"]
        assert end <= t["size"]
        # repr(C) pads the end only up to the alignment.
        assert t["size"] - end < t["align"], f"{name} has {t['size'] - end} bytes of tail padding"


def test_explicit_padding_leaves_no_hole_in_the_samples_sent_as_bytes():
    # Sensing, Tick and WheelCommand carry `_reserved` fields so that no byte is padding.
    for name in ("Sensing", "Tick", "WheelCommand", "Neighbour", "PlantConfig", "SensingConfig", "ModelRequest",
                 "ModelRobot", "ModelReply"):
        t = layout()[name]
        covered = sum(f["size"] for f in t["fields"].values())
        assert covered == t["size"], name


def test_offsets_of_the_agent_messages():
    s = layout()["Sensing"]["fields"]
    assert [(k, v["offset"]) for k, v in s.items()] == [
        ("tick", 0),
        ("time_s", 8),
        ("robot_id", 16),
        ("neighbour_count", 20),
        ("pose", 24),
        ("neighbours", 48),
        ("heading_rad", 528),
        ("sent_ns", 536),
        ("stop", 544),
        ("frame", 545),
        ("_reserved", 546),
    ]
    w = layout()["WheelCommand"]["fields"]
    assert [(k, v["offset"]) for k, v in w.items()] == [
        ("tick", 0),
        ("robot_id", 8),
        ("_reserved", 12),
        ("wheels", 16),
        ("sensing_sent_ns", 32),
        ("sensing_received_ns", 40),
        ("sent_ns", 48),
    ]
    r = layout()["RunConfig"]["fields"]
    assert r["launcher_pid"]["offset"] == 68
    assert r["event_kind"] == {"offset": 72, "size": 4}
    assert r["initial_poses"] == {"offset": 80, "size": 16 * 24}
    assert r["edges"] == {"offset": 464, "size": 120 * 16}
    assert r["plant"]["offset"] == 2384 and r["sensing"]["offset"] == 2440
    p = layout()["PlantConfig"]["fields"]
    assert [(k, v["offset"]) for k, v in p.items()][:4] == [
        ("model", 0),
        ("_reserved", 1),
        ("step_timeout_ms", 4),
        ("mass_kg", 8),
    ]
    m = layout()["ModelRequest"]["fields"]
    assert [(k, v["offset"]) for k, v in m.items()] == [
        ("tick", 0),
        ("dt_s", 8),
        ("robot_count", 16),
        ("stop", 20),
        ("_reserved", 21),
        ("wheels", 24),
    ]
    m = layout()["ModelReply"]["fields"]
    assert [(k, v["offset"]) for k, v in m.items()] == [
        ("tick", 0),
        ("robot_count", 8),
        ("_reserved", 12),
        ("robots", 16),
    ]
    q = layout()["SensingConfig"]["fields"]
    assert [(k, v["offset"]) for k, v in q.items()] == [
        ("noise_std_m", 0),
        ("dropout", 8),
        ("heading_noise_std_rad", 16),
        ("seed", 24),
        ("delay_ticks", 32),
        ("frame", 36),
        ("model", 37),
        ("_reserved", 38),
        ("range_m", 40),
        ("fov_deg", 48),
    ]


def test_type_names_are_the_rust_type_names():
    names = {k: v["type_name"] for k, v in layout().items()}
    assert names["Sensing"] == "formation::plant_to_agent::Sensing"
    assert names["Neighbour"] == "formation::plant_to_agent::Neighbour"
    assert names["WheelCommand"] == "formation::agent_to_plant::WheelCommand"
    assert names["RunConfig"] == "formation::launch_to_all::RunConfig"
    assert names["Pose"] == "formation::Pose"
    assert names["WheelSpeeds"] == "formation::WheelSpeeds"
    assert names["Tick"] == "formation::launch_to_plant::Tick"
    assert names["Frame"] == "formation::plant_to_launch::Frame"
    # iceoryx2 takes the name from type_name(), as for its own cross-language examples.
    import iceoryx2 as iox2

    for cls in messages.TYPES.values():
        assert iox2.get_type_name(cls) == cls.type_name()


def test_the_command_prints_the_layout_as_json():
    out = subprocess.run(
        [sys.executable, "-m", "formation.layout"], cwd=PYTHON_DIR, capture_output=True, text=True, check=True
    )
    assert json.loads(out.stdout) == layout()


def test_structures_round_trip_through_bytes():
    s = messages.Sensing(tick=7, time_s=0.35, robot_id=2, neighbour_count=1, heading_rad=1.5, sent_ns=99, stop=1)
    s.neighbours[0].id = 3
    s.neighbours[0].displacement_m[1] = -2.5
    raw = bytes(s)
    assert len(raw) == 552
    assert int.from_bytes(raw[0:8], "little") == 7
    assert raw[544] == 1
    back = messages.Sensing.from_buffer_copy(raw)
    assert back.neighbours[0].id == 3 and back.neighbours[0].displacement_m[1] == -2.5
    assert ctypes.sizeof(messages.WheelCommand()) == 56
