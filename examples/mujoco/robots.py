"""The paper's robots (Pioneer P3-DX) in MuJoCo: the MJCF of N robots at their initial poses, and
a fleet that runs one plant tick of them under commanded wheel rim speeds.

Each robot is a chassis on four joints (slide x, slide y, slide z, hinge z: it moves on the floor
and turns, gravity presses it down, it cannot roll or pitch) and two driven wheels on hinges, whose
sphere collision geoms touch the floor through friction contacts (no slip: MuJoCo's no-slip solver
removes the contacts' soft-constraint creep). The chassis' origin is the axle mid-point, the pose
the plant reports. The motors are the built-in dynamic plant's velocity loops
(``math/src/dynamics.rs``): τ = clamp(k_v (u − r ω_wheel)/r, ±τ_max), recomputed every sub-step
(5 ms) and held over it while MuJoCo takes its own smaller steps. README.md says why.

    python robots.py > robots.xml     # the default three robots' MJCF, for MuJoCo's viewer
"""

import math
import sys

import mujoco

#: The built-in dynamic plant's P3-DX (math/src/dynamics.rs, docs/scenarios.md).
P3DX = {
    "mass_kg": 9.0,
    "yaw_inertia_kgm2": 9.0 * (0.455**2 + 0.381**2) / 12.0,
    "wheel_radius_m": 0.0975,
    "velocity_gain": 2.0,
    "max_torque_nm": 3.0,
    "substep_s": 0.005,
}
AXLE_TRACK_M = 0.331

#: MuJoCo's own step, s: ten per 5 ms sub-step.
TIMESTEP_S = 0.0005
#: Each wheel's own mass, kg (at most; see wheel_mass), and width, m: light, and their share of the
#: robot's inertia is taken off the chassis so that the whole has the plant's m and I.
WHEEL_MASS_KG = 0.1
WHEEL_WIDTH_M = 0.047
#: Rubber on the floor. The largest rim force is τ_max / r = 31 N per wheel against a normal load
#: of m g / 2 = 44 N.
FRICTION = 1.0
#: The contacts' stiffness: a time constant of two MuJoCo steps, critically damped; the wheels then
#: sink into the floor by less than a micrometre, so they roll on their radius.
SOLREF = (2 * TIMESTEP_S, 1.0)
SOLIMP = (0.99, 0.999, 0.001)


def wheel_inertia(mass_kg, radius_m, width_m):
    """A uniform disc's (spin, across) inertia about its centre, kg·m²."""
    spin = 0.5 * mass_kg * radius_m**2
    across = mass_kg * (3.0 * radius_m**2 + width_m**2) / 12.0
    return spin, across


def wheel_mass(params, axle_track_m):
    """Each wheel's mass, kg: WHEEL_MASS_KG, or less so that the wheels take at most a tenth of
    the robot's mass and of its yaw inertia (a light or slim robot of the scenario's keys)."""
    r = params["wheel_radius_m"]
    spin, across = wheel_inertia(1.0, r, WHEEL_WIDTH_M)
    per_kg_mass = 2.0 * (1.0 + spin / r**2)
    per_kg_yaw = 2.0 * (across + (0.5 * axle_track_m) ** 2) + spin * axle_track_m**2 / (2.0 * r**2)
    return min(WHEEL_MASS_KG, 0.1 * params["mass_kg"] / per_kg_mass, 0.1 * params["yaw_inertia_kgm2"] / per_kg_yaw)


def chassis_inertia(params, axle_track_m):
    """The chassis' mass and yaw inertia such that chassis plus rolling wheels have the plant's
    m and I: rolling without slip, the wheels add 2 (m_w + I_s/r²) to the mass and
    2 (I_a + m_w (l/2)²) + I_s l²/(2 r²) to the yaw inertia (their kinetic energy at v and ω)."""
    r = params["wheel_radius_m"]
    m_w = wheel_mass(params, axle_track_m)
    spin, across = wheel_inertia(m_w, r, WHEEL_WIDTH_M)
    mass = params["mass_kg"] - 2.0 * (m_w + spin / r**2)
    yaw = (params["yaw_inertia_kgm2"] - 2.0 * (across + m_w * (0.5 * axle_track_m) ** 2)
           - spin * axle_track_m**2 / (2.0 * r**2))
    return mass, yaw


def mjcf(initial_poses, params=P3DX, axle_track_m=AXLE_TRACK_M):
    """The MJCF text of one robot per initial pose (x_m, y_m, theta_rad)."""
    r = params["wheel_radius_m"]
    half = 0.5 * axle_track_m
    mass, yaw = chassis_inertia(params, axle_track_m)
    m_w = wheel_mass(params, axle_track_m)
    spin, across = wheel_inertia(m_w, r, WHEEL_WIDTH_M)
    tau = params["max_torque_nm"]
    bodies, motors, keys = [], [], []
    for i, (x, y, theta) in enumerate(initial_poses, start=1):
        wheels = []
        for side, dy in (("left", half), ("right", -half)):
            wheels.append(f"""
      <body name="r{i}_{side}" pos="0 {dy!r} 0">
        <joint name="r{i}_{side}" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="{m_w!r}" diaginertia="{across!r} {spin!r} {across!r}"/>
        <geom type="sphere" size="{r!r}" contype="0" conaffinity="1" condim="3" friction="{FRICTION!r} 0 0"
              solref="{SOLREF[0]!r} {SOLREF[1]!r}" solimp="{SOLIMP[0]!r} {SOLIMP[1]!r} {SOLIMP[2]!r}" group="3"/>
        <geom type="cylinder" size="{r!r} {0.5 * WHEEL_WIDTH_M!r}" euler="90 0 0" contype="0" conaffinity="0"
              mass="0" rgba="0.1 0.1 0.1 1"/>
      </body>""")
            motors.append(f'    <motor name="r{i}_{side}" joint="r{i}_{side}" gear="1" '
                          f'ctrllimited="true" ctrlrange="{-tau!r} {tau!r}"/>')
        bodies.append(f"""
    <body name="r{i}" pos="0 0 {r!r}">
      <joint name="r{i}_x" type="slide" axis="1 0 0"/>
      <joint name="r{i}_y" type="slide" axis="0 1 0"/>
      <joint name="r{i}_z" type="slide" axis="0 0 1"/>
      <joint name="r{i}_yaw" type="hinge" axis="0 0 1"/>
      <inertial pos="0 0 0" mass="{mass!r}" diaginertia="{yaw!r} {yaw!r} {yaw!r}"/>
      <geom type="box" size="0.2275 0.1905 0.08" pos="-0.03 0 0.06" contype="0" conaffinity="0" mass="0"
            rgba="0.8 0.1 0.1 1"/>{"".join(wheels)}
    </body>""")
        keys.append(f"{x!r} {y!r} 0 {theta!r} 0 0")
    return f"""<mujoco model="p3dx-formation">
  <!-- Generated by examples/mujoco/robots.py: {len(initial_poses)} Pioneer P3-DX on a flat floor. -->
  <option timestep="{TIMESTEP_S!r}" integrator="Euler" cone="elliptic" noslip_iterations="20"/>
  <worldbody>
    <light pos="0 0 10" dir="0 0 -1"/>
    <geom name="floor" type="plane" size="0 0 0.05" contype="1" conaffinity="0" friction="{FRICTION!r} 0 0"
          solref="{SOLREF[0]!r} {SOLREF[1]!r}" solimp="{SOLIMP[0]!r} {SOLIMP[1]!r} {SOLIMP[2]!r}"
          rgba="0.8 0.8 0.8 1"/>{"".join(bodies)}
  </worldbody>
  <actuator>
{chr(10).join(motors)}
  </actuator>
  <keyframe>
    <key name="start" qpos="{" ".join(keys)}"/>
  </keyframe>
</mujoco>
"""


def wrap_angle(a):
    """a in [−π, π)."""
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a < 0.0:
        a += 2.0 * math.pi
    return a - math.pi


class Fleet:
    """N robots in one MuJoCo world, stepped a plant tick at a time."""

    def __init__(self, initial_poses, params=P3DX, axle_track_m=AXLE_TRACK_M):
        self.params = dict(params)
        self.axle_track_m = axle_track_m
        self.model = mujoco.MjModel.from_xml_string(mjcf(initial_poses, self.params, axle_track_m))
        self.data = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
        mujoco.mj_forward(self.model, self.data)
        self.n = len(initial_poses)
        m = self.model
        jnt = lambda name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        self.qpos = [(m.jnt_qposadr[jnt(f"r{i}_x")], m.jnt_qposadr[jnt(f"r{i}_y")],
                      m.jnt_qposadr[jnt(f"r{i}_yaw")]) for i in range(1, self.n + 1)]
        self.wheel_dof = [(m.jnt_dofadr[jnt(f"r{i}_left")], m.jnt_dofadr[jnt(f"r{i}_right")])
                          for i in range(1, self.n + 1)]

    def pose(self, i):
        """Robot i's (x, y, theta) of its axle mid-point."""
        ax, ay, ayaw = self.qpos[i]
        q = self.data.qpos
        return (float(q[ax]), float(q[ay]), wrap_angle(float(q[ayaw])))

    def rims(self, i):
        """Robot i's wheel rim speeds (left, right), m/s: r times the wheels' angular speeds."""
        r = self.params["wheel_radius_m"]
        dl, dr = self.wheel_dof[i]
        return (r * float(self.data.qvel[dl]), r * float(self.data.qvel[dr]))

    def step(self, dt_s, wheels):
        """One tick of dt_s under the commanded rim speeds `wheels` [(left, right)] (m/s). Returns
        per robot (pose, applied, torque): the pose and rim speeds at the end of the tick and the
        torques of the tick's first sub-step."""
        p = self.params
        r, kv, tmax = p["wheel_radius_m"], p["velocity_gain"], p["max_torque_nm"]
        substeps = max(1, math.ceil(dt_s / p["substep_s"] - 1e-9))
        h = dt_s / substeps
        mj_steps = max(1, math.ceil(h / TIMESTEP_S - 1e-9))
        self.model.opt.timestep = h / mj_steps  # the hold is exactly a whole number of steps
        first = None
        for _ in range(substeps):
            torques = []
            for i, (ul, ur) in enumerate(wheels):
                vl, vr = self.rims(i)
                tl = min(tmax, max(-tmax, kv * (ul - vl) / r))
                tr = min(tmax, max(-tmax, kv * (ur - vr) / r))
                self.data.ctrl[2 * i] = tl
                self.data.ctrl[2 * i + 1] = tr
                torques.append((tl, tr))
            if first is None:
                first = torques
            mujoco.mj_step(self.model, self.data, nstep=mj_steps)
        return [(self.pose(i), self.rims(i), first[i]) for i in range(self.n)]


if __name__ == "__main__":
    sys.stdout.write(mjcf([(0.0, 0.0, 0.0), (5.0, 0.0, math.pi / 2), (2.2, 5.3, math.pi)]))
