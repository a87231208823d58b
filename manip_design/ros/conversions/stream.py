"""The trajectory stream: JointState and PointStamped messages of a sampled cycle."""

from dataclasses import dataclass
from typing import List, Tuple

from builtin_interfaces.msg import Time
from geometry_msgs.msg import PointStamped
import numpy as np
from sensor_msgs.msg import JointState

from manip_design.action import OptimiseDesign
from manip_design.srv import EvaluateDesign, PlanTrajectory, SolveDGM, SolveIDM, SolveIGM
from .designs import BASE_FRAME_ID, NANOSECONDS_PER_SECOND
from ...mechanisms.solver import Mechanism
from ...model.kinematics import JOINT_NAMES, PASSIVE_JACOBIAN, PASSIVE_JOINT_NAMES
from ...motion.mechanism_trajectory import MechanismSamples
from ...motion.trajectory import TrajectorySamples

# --- the trajectory stream ------------------------------------------------------------------


@dataclass(frozen=True)
class StreamFrames:
    """One cycle's samples as the plain values the stream publishes, computed once.

    Attributes
    ----------
    t_ns : list of int
        Sample times from the cycle's start (ns).
    position, velocity, effort : list of list of float
        Per sample, the JointState fields over JOINT_NAMES (rad, rad/s, N m).
    x_ee : list of list of float
        Per sample, the end-effector point X (m, F0).
    names : tuple of str
        The joints, in the order of the values: the pallet loader's JOINT_NAMES, or a
        declared mechanism's joints in its file's order.
    """

    t_ns: List[int]
    position: List[List[float]]
    velocity: List[List[float]]
    effort: List[List[float]]
    x_ee: List[List[float]]
    names: Tuple[str, ...] = JOINT_NAMES

    def __len__(self) -> int:
        return len(self.t_ns)


def stream_frames(samples: TrajectorySamples) -> StreamFrames:
    """Return the StreamFrames of TrajectorySamples.

    Positions and velocities of all seven joints; effort holds the actuator torques of q1
    and q2 (N m) and 0 for the passive joints, which no actuator drives.
    """
    count = len(samples.t_s)
    return StreamFrames(
        t_ns=[int(round(t_s * NANOSECONDS_PER_SECOND)) for t_s in samples.t_s.tolist()],
        position=np.hstack([samples.q_active, samples.q_passive]).tolist(),
        # The passive joints' rates follow from eq. (37), a constant map.
        velocity=np.hstack([samples.qd_active, samples.qd_active @ PASSIVE_JACOBIAN.T]).tolist(),
        effort=np.hstack([samples.tau_nm,
                          np.zeros((count, len(PASSIVE_JOINT_NAMES)))]).tolist(),
        x_ee=samples.x_ee.tolist())


def mechanism_stream_frames(motion: MechanismSamples, mechanism: Mechanism) -> StreamFrames:
    """Return the StreamFrames of a declared mechanism's samples, its joints in file order.

    Positions and rates of every joint (the passive ones' rates H qd); effort holds the
    actuator torques at the active joints and 0 at the passive ones.
    """
    samples = motion.samples
    count, joints = len(samples.t_s), len(mechanism.spec.joint_names)
    position, velocity, effort = (np.zeros((count, joints)) for _ in range(3))
    position[:, mechanism.active] = samples.q_active
    position[:, mechanism.passive] = samples.q_passive
    velocity[:, mechanism.active] = samples.qd_active
    if motion.qd_passive is not None:
        velocity[:, mechanism.passive] = motion.qd_passive
    effort[:, mechanism.active] = samples.tau_nm
    return StreamFrames(
        t_ns=[int(round(t_s * NANOSECONDS_PER_SECOND)) for t_s in samples.t_s.tolist()],
        position=position.tolist(), velocity=velocity.tolist(), effort=effort.tolist(),
        x_ee=samples.x_ee.tolist(), names=tuple(mechanism.spec.joint_names))


def stamp_of(nanoseconds: int) -> Time:
    """Return the builtin_interfaces/Time of a clock reading in ns."""
    seconds, nanosec = divmod(nanoseconds, NANOSECONDS_PER_SECOND)
    return Time(sec=seconds, nanosec=nanosec)


def joint_state(frames: StreamFrames, index: int, stamp: Time) -> JointState:
    """Return the JointState of sample `index` (every joint, in the order of frames.names)."""
    msg = JointState(name=list(frames.names), position=frames.position[index],
                     velocity=frames.velocity[index], effort=frames.effort[index])
    msg.header.stamp = stamp
    msg.header.frame_id = BASE_FRAME_ID
    return msg


def end_effector_point(frames: StreamFrames, index: int, stamp: Time) -> PointStamped:
    """Return the end-effector point X of sample `index` as a PointStamped (m, F0)."""
    msg = PointStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = BASE_FRAME_ID
    msg.point.x, msg.point.y = frames.x_ee[index]
    return msg


RESPONSE_TYPES = (SolveIGM.Response, SolveDGM.Response, SolveIDM.Response,
                  EvaluateDesign.Response, OptimiseDesign.Result, PlanTrajectory.Response)
