"""The samples of the formation runtime as ctypes structures.

Each class has the same ``#[repr(C)]`` layout as its Rust type in ``messages/src/`` and
returns the Rust ``#[type_name(...)]`` from ``type_name()``, which is what iceoryx2 compares when a
process opens a service: a Python port and a Rust port of one service only meet if name, size and
alignment agree. Field names are the Rust ones; ``python -m formation.layout`` prints every
offset so that a Rust test can compare them with ``offset_of!``.

Physical quantities are f64 in SI units, named with their unit, as on the Rust side; time stamps
(``*_ns``) are CLOCK_MONOTONIC nanoseconds (``time.monotonic_ns()``).
"""

import ctypes

#: The largest formation the message types are sized for (``messages::MAX_ROBOTS``).
MAX_ROBOTS = 16
#: The most neighbours one robot can have (``messages::MAX_NEIGHBOURS``).
MAX_NEIGHBOURS = MAX_ROBOTS - 1
#: The most edges of a formation (``messages::MAX_EDGES``).
MAX_EDGES = MAX_ROBOTS * (MAX_ROBOTS - 1) // 2

f64 = ctypes.c_double
u64 = ctypes.c_uint64
u32 = ctypes.c_uint32
u8 = ctypes.c_uint8


class _Message(ctypes.Structure):
    """A message type: a C structure with the Rust type name iceoryx2 matches on."""

    _type_name = ""

    @classmethod
    def type_name(cls) -> str:
        """The iceoryx2 type name: the Rust type's ``#[type_name(...)]``."""
        return cls._type_name

    def __repr__(self) -> str:
        parts = []
        for name, _ in self._fields_:
            value = getattr(self, name)
            if isinstance(value, ctypes.Array):
                value = list(value)
            parts.append(f"{name}={value!r}")
        return f"{type(self).__name__}({', '.join(parts)})"


class Pose(_Message):
    """A robot's pose: the mid-point of its wheel axle and its heading, world frame."""

    _type_name = "formation::Pose"
    _fields_ = [
        ("x_m", f64),
        ("y_m", f64),
        ("theta_rad", f64),
    ]


class WheelSpeeds(_Message):
    """Linear speeds of the two driving wheels, m/s."""

    _type_name = "formation::WheelSpeeds"
    _fields_ = [
        ("left_mps", f64),
        ("right_mps", f64),
    ]


class Neighbour(_Message):
    """One neighbour j of robot i as robot i senses it (``plant_to_agent::Neighbour``)."""

    _type_name = "formation::plant_to_agent::Neighbour"
    _fields_ = [
        ("id", u32),
        ("_reserved", u32),
        # p_j - p_i of the control points, m, in the frame `Sensing.frame` says.
        ("displacement_m", f64 * 2),
        ("desired_distance_m", f64),
    ]


class Sensing(_Message):
    """What robot i sees at tick k: the input of its controller (``plant_to_agent::Sensing``)."""

    _type_name = "formation::plant_to_agent::Sensing"
    _fields_ = [
        ("tick", u64),
        ("time_s", f64),
        ("robot_id", u32),
        ("neighbour_count", u32),
        ("pose", Pose),
        ("neighbours", Neighbour * MAX_NEIGHBOURS),
        ("heading_rad", f64),
        ("sent_ns", u64),
        # 1: the run is over, the agent exits.
        ("stop", u8),
        # 0: displacements in the world frame; 1: in robot i's own frame.
        ("frame", u8),
        ("_reserved", u8 * 6),
    ]


class WheelCommand(_Message):
    """Robot i's wheel command for tick k (``agent_to_plant::WheelCommand``)."""

    _type_name = "formation::agent_to_plant::WheelCommand"
    _fields_ = [
        ("tick", u64),
        ("robot_id", u32),
        ("_reserved", u32),
        ("wheels", WheelSpeeds),
        ("sensing_sent_ns", u64),
        ("sensing_received_ns", u64),
        ("sent_ns", u64),
    ]


class EdgeSpec(_Message):
    """One edge (i, j) of the formation graph with its desired distance."""

    _type_name = "formation::launch_to_all::EdgeSpec"
    _fields_ = [
        ("i", u32),
        ("j", u32),
        ("distance_m", f64),
    ]


class PlantConfig(_Message):
    """``[plant]`` of the scenario."""

    _type_name = "formation::launch_to_all::PlantConfig"
    _fields_ = [
        # PLANT_KINEMATIC, PLANT_DYNAMIC or PLANT_EXTERNAL.
        ("model", u8),
        ("_reserved", u8 * 3),
        # The external model: the longest the plant waits for a step's reply, ms.
        ("step_timeout_ms", u32),
        ("mass_kg", f64),
        ("yaw_inertia_kgm2", f64),
        ("wheel_radius_m", f64),
        ("velocity_gain", f64),
        ("max_torque_nm", f64),
        ("substep_s", f64),
    ]


class SensingConfig(_Message):
    """``[sensing]`` of the scenario."""

    _type_name = "formation::launch_to_all::SensingConfig"
    _fields_ = [
        ("noise_std_m", f64),
        ("dropout", f64),
        ("heading_noise_std_rad", f64),
        ("seed", u64),
        ("delay_ticks", u32),
        ("frame", u8),
        # SENSOR_MODEL_CAMERA or SENSOR_MODEL_RANGE_BEARING (``[sensing] model``).
        ("model", u8),
        ("_reserved", u8 * 2),
        # The range-and-bearing model's range, m, and field of view, degrees (0 for the others).
        ("range_m", f64),
        ("fov_deg", f64),
    ]


#: ``SensingConfig.model``: the camera-like sensor (ideal when it adds nothing).
SENSOR_MODEL_CAMERA = 0
#: ``SensingConfig.model``: the range-and-bearing sensor (limited range and field of view).
SENSOR_MODEL_RANGE_BEARING = 1


#: ``RunConfig.event_kind`` (``EventKind::code``): unix datagram sockets, iceoryx2's default.
EVENT_KIND_SOCKET = 0
#: ``RunConfig.event_kind``: futex words in shared memory (``ipc::futex_event``), which only the
#: system's Rust processes speak; iceoryx2's Python binding has socket events only.
EVENT_KIND_FUTEX = 1


class RunConfig(_Message):
    """The run's parameters, on the launcher's blackboard (``launch_to_all::RunConfig``)."""

    _type_name = "formation::launch_to_all::RunConfig"
    _fields_ = [
        ("rate_hz", f64),
        ("gain", f64),
        ("velocity_mps", f64 * 2),
        ("axle_track_m", f64),
        ("lookahead_m", f64),
        ("max_wheel_speed_mps", f64),
        ("hold_ticks", u32),
        ("robot_count", u32),
        ("edge_count", u32),
        ("launcher_pid", u32),
        # EVENT_KIND_SOCKET or EVENT_KIND_FUTEX: how the run's events wake a process.
        ("event_kind", u32),
        ("_reserved", u32),
        ("initial_poses", Pose * MAX_ROBOTS),
        ("edges", EdgeSpec * MAX_EDGES),
        ("plant", PlantConfig),
        ("sensing", SensingConfig),
    ]


class Tick(_Message):
    """The launcher's clock: start tick k (or stop) (``launch_to_plant::Tick``)."""

    _type_name = "formation::launch_to_plant::Tick"
    _fields_ = [
        ("tick", u64),
        ("time_s", f64),
        ("command_deadline_ns", u64),
        ("sent_ns", u64),
        ("stop", u8),
        ("_reserved", u8 * 7),
    ]


class RobotState(_Message):
    """Robot i in the frame of tick k (``plant_to_launch::RobotState``)."""

    _type_name = "formation::plant_to_launch::RobotState"
    _fields_ = [
        ("pose", Pose),
        ("applied", WheelSpeeds),
        ("wheels", WheelSpeeds),
        ("torque_nm", f64 * 2),
        ("command", u8),
        ("_reserved", u8 * 7),
        ("sensing_latency_ns", u64),
        ("command_latency_ns", u64),
        # The command as sent, before the motors' saturation (fresh or rejected ones).
        ("commanded", WheelSpeeds),
    ]


class EdgeState(_Message):
    """Edge (i, j) in the frame of tick k (``plant_to_launch::EdgeState``)."""

    _type_name = "formation::plant_to_launch::EdgeState"
    _fields_ = [
        ("i", u32),
        ("j", u32),
        ("distance_m", f64),
        ("error_m", f64),
    ]


class Frame(_Message):
    """The plant's report of tick k to the launcher (``plant_to_launch::Frame``)."""

    _type_name = "formation::plant_to_launch::Frame"
    _fields_ = [
        ("tick", u64),
        ("time_s", f64),
        ("robot_count", u32),
        ("edge_count", u32),
        ("robots", RobotState * MAX_ROBOTS),
        ("edges", EdgeState * MAX_EDGES),
        ("tick_received_ns", u64),
        ("sent_ns", u64),
        # The sample each robot's agent was sent for this tick, as delivered.
        ("sensing", Sensing * MAX_ROBOTS),
    ]


class ModelRequest(_Message):
    """The plant asks an external model for tick k's step (``plant_to_model::ModelRequest``)."""

    _type_name = "formation::plant_to_model::ModelRequest"
    _fields_ = [
        ("tick", u64),
        ("dt_s", f64),
        ("robot_count", u32),
        # 1: the run is over, the model program leaves.
        ("stop", u8),
        ("_reserved", u8 * 3),
        # Robot i+1's wheel rim speeds applied over the tick (saturated, watchdog-held), m/s.
        ("wheels", WheelSpeeds * MAX_ROBOTS),
    ]


class ModelRobot(_Message):
    """Robot i at the end of the tick, as the model has it (``plant_to_model::ModelRobot``)."""

    _type_name = "formation::plant_to_model::ModelRobot"
    _fields_ = [
        ("pose", Pose),
        ("applied", WheelSpeeds),
        ("torque_nm", f64 * 2),
    ]


class ModelReply(_Message):
    """An external model's answer to the request of ``tick`` (``plant_to_model::ModelReply``)."""

    _type_name = "formation::plant_to_model::ModelReply"
    _fields_ = [
        ("tick", u64),
        ("robot_count", u32),
        ("_reserved", u32),
        ("robots", ModelRobot * MAX_ROBOTS),
    ]


#: Every message type, by its Rust type's name.
TYPES = {
    "Pose": Pose,
    "WheelSpeeds": WheelSpeeds,
    "Neighbour": Neighbour,
    "Sensing": Sensing,
    "WheelCommand": WheelCommand,
    "EdgeSpec": EdgeSpec,
    "PlantConfig": PlantConfig,
    "SensingConfig": SensingConfig,
    "RunConfig": RunConfig,
    "Tick": Tick,
    "RobotState": RobotState,
    "EdgeState": EdgeState,
    "Frame": Frame,
    "ModelRequest": ModelRequest,
    "ModelRobot": ModelRobot,
    "ModelReply": ModelReply,
}

#: `PlantConfig.model` values.
PLANT_KINEMATIC = 0
PLANT_DYNAMIC = 1
PLANT_EXTERNAL = 2

#: `Sensing.frame` values.
FRAME_WORLD = 0
FRAME_BODY = 1
