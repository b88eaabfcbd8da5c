"""The pendulum as a MuJoCo model (MJCF): what the MJX simulator and MuJoCo C step."""
from __future__ import annotations

from jpgpe.tasks.pendulum.physics import GRAVITY, POINT_POLE, Pole
from jpgpe.validation import one_of

JACOBIANS = ("auto", "sparse", "dense")


def make_mjcf(u_max: float, damping: float, dt: float, jacobian: str = "auto", *,
              pole: Pole = POINT_POLE, frictionloss: float = 0.0) -> str:
    """MJCF of the pendulum: hinge about y at the origin, ``pole``'s centre of mass at
    (0, 0, -length).

    MuJoCo's Euler integrator (semi-implicit, damping integrated implicitly), contacts
    disabled, one motor of gear ``u_max`` with its control limited to [-1, 1]. Without
    ``frictionloss`` constraints are disabled too (so MJX's forward pass skips constraint
    assembly and the solver); with it (Coulomb friction of that bound, N m) they are on,
    with a near-hard friction constraint (``solimpfriction`` 0.9999, ``solreffriction``
    0.02 = 2 dt at dt = 0.01, which aims to stop a sticking joint in one step).
    ``jacobian`` ("sparse", "dense" or "auto") is MuJoCo's option of that name; in MJX it
    picks how the 1x1 mass matrix is factorised (elementwise for "sparse", a batched
    Cholesky for "dense"; "auto" is MuJoCo's default, dense in MJX off TPUs). The physics is
    the same either way, up to float rounding; MuJoCo C is unaffected.
    """
    # repr of np.float64 is not XML
    u_max, damping, dt, frictionloss = map(float, (u_max, damping, dt, frictionloss))
    mass, length, com = map(float, pole)
    one_of("jacobian", jacobian, JACOBIANS)
    constraint = "enable" if frictionloss else "disable"
    friction = (f' frictionloss="{frictionloss!r}" solimpfriction="0.9999 0.9999 0.001 0.5 2"'
                f' solreffriction="0.02 1"' if frictionloss else "")
    return f"""
<mujoco model="underpowered_pendulum">
  <compiler angle="radian" inertiafromgeom="false"/>
  <option timestep="{dt!r}" integrator="Euler" gravity="0 0 {-GRAVITY!r}" jacobian="{jacobian}">
    <flag contact="disable" constraint="{constraint}"/>
  </option>
  <worldbody>
    <body name="pole" pos="0 0 0">
      <joint name="hinge" type="hinge" axis="0 1 0" pos="0 0 0" damping="{damping!r}"{friction}/>
      <inertial pos="0 0 {-length!r}" mass="{mass!r}"
                diaginertia="{com!r} {com!r} {com!r}"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="torque" joint="hinge" gear="{u_max!r}" ctrlrange="-1 1" ctrllimited="true"/>
  </actuator>
</mujoco>
"""
