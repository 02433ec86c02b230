"""The resolved-rate law: commanded twist = feed-forward + pose-error feedback.

    v = v_d + K e,   e = [p_d - p;  log(R_d R^T)],   K = diag(k_p I3, k_o I3)

e is in the world frame: the orientation error is the rotation vector taking the current
orientation to the target one.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .rotations import Array


class ControlLaw:
    """Preallocated evaluation of the law; `twist` writes into `self.v` (6,), the error into
    `self.e` (6,) and the current tool orientation into `self.quat` (4,) [w x y z].

    It runs once per control step, so it allocates nothing: every call writes into arrays
    (and views of them) made here."""

    def __init__(self, gain_position: float, gain_orientation: float) -> None:
        self.kp = gain_position
        self.ko = gain_orientation
        self.K = np.array([gain_position] * 3 + [gain_orientation] * 3)  # diag(K) [1/s]
        self.v = np.zeros(6)
        self.e = np.zeros(6)
        self.quat = np.zeros(4)
        self._e_p, self._e_r = self.e[:3], self.e[3:]
        self._qi = np.zeros(4)
        self._conj = np.array([1.0, -1.0, -1.0, -1.0])  # q * conj = the conjugate, as mju_negQuat
        self._qe = np.zeros(4)

    def twist(self, p: Array, R: Array, p_d: Array, quat_d: Array, v_d: Array) -> Array:
        """p (3,), R (3, 3) or (9,) row-major current tool pose; p_d (3,), quat_d (4,)
        [w x y z] target pose; v_d (6,) target twist. Returns v (6,) and leaves the error in
        `self.e` (6,)."""
        np.subtract(p_d, p, out=self._e_p)
        mujoco.mju_mat2Quat(self.quat, R if R.ndim == 1 else R.ravel())
        np.multiply(self.quat, self._conj, out=self._qi)
        mujoco.mju_mulQuat(self._qe, quat_d, self._qi)
        if self._qe[0] < 0.0:  # the short way round
            np.negative(self._qe, out=self._qe)
        mujoco.mju_quat2Vel(self._e_r, self._qe, 1.0)
        np.multiply(self.e, self.K, out=self.v)
        np.add(self.v, v_d, out=self.v)
        return self.v
