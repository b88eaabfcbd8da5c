"""The pendulum as a MuJoCo model (MJCF): what the MJX simulator and MuJoCo C step."""
from __future__ import annotations

from jpgpe.tasks.pendulum.physics import GRAVITY, LENGTH, MASS, POLE_INERTIA
from jpgpe.validation import one_of

JACOBIANS = ("auto", "sparse", "dense")


def make_mjcf(u_max: float, damping: float, dt: float, jacobian: str = "auto") -> str:
    """MJCF of the pendulum: hinge about y at the origin, point mass at (0, 0, -LENGTH).

    MuJoCo's Euler integrator (semi-implicit, damping integrated implicitly), contacts and
    constraints disabled (so MJX's forward pass skips collision, constraint assembly and
    the solver), one motor of gear ``u_max`` with its control limited to [-1, 1].
    ``jacobian`` ("sparse", "dense" or "auto") is MuJoCo's option of that name; in MJX it
    picks how the 1x1 mass matrix is factorised (elementwise for "sparse", a batched
    Cholesky for "dense"; "auto" is MuJoCo's default, dense in MJX off TPUs). The physics is
    the same either way, up to float rounding; MuJoCo C is unaffected.
    """
    u_max, damping, dt = float(u_max), float(damping), float(dt)  # repr of np.float64 is not XML
    one_of("jacobian", jacobian, JACOBIANS)
    return f"""
<mujoco model="underpowered_pendulum">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="{dt!r}" integrator="Euler" gravity="0 0 {-GRAVITY!r}" jacobian="{jacobian}">
    <flag contact="disable" constraint="disable"/>
  </option>
  <worldbody>
    <body name="pole" pos="0 0 0">
      <joint name="hinge" type="hinge" axis="0 1 0" pos="0 0 0" damping="{damping!r}"/>
      <inertial pos="0 0 {-LENGTH!r}" mass="{MASS!r}"
                diaginertia="{POLE_INERTIA!r} {POLE_INERTIA!r} {POLE_INERTIA!r}"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="torque" joint="hinge" gear="{u_max!r}" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
"""
