<!-- The XK-I robot in MuJoCo, for the speed comparisons (python/bench/speed.py,
     python/bench/mujoco_speed.py): a thin shell (m1 0.6 kg as 0.5994 kg of shell and the
     twin's 0.0006 kg yoke, I1 0.009 kg m^2, r 0.15 m) on a plane, the light yoke on the pitch
     axle and the pendulum (m2 0.51 kg, I2 0.0017 kg m^2 about its centre, l 0.1 m) on the
     roll axis, each joint with the drivetrain's armature (J_rotor N^2 = 1e-3 kg m^2), viscous
     friction (1e-3 N m s) and Coulomb friction (frictionloss 0.02 N m); dt 1 ms as the twin,
     the implicitfast integrator, an elliptic friction cone, one solver iteration.
     Checked against the twin's exact planar model by python/bench/fidelity.py: the 0.2 N m
     pulse's distance, shell rate and pendulum angle within 1 % (0.03 %, 0.25 %, 0.70 %). -->
<mujoco model="xk1">
  <option timestep="0.001" integrator="implicitfast" cone="elliptic" iterations="1"
          gravity="0 0 -9.8"/>
  <default>
    <joint armature="0.001" damping="0.001" frictionloss="0.02"/>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="50 50 0.1" friction="1 0.005 0.0001"/>
    <body name="shell" pos="0 0 0.15">
      <freejoint/>
      <inertial pos="0 0 0" mass="0.5994" diaginertia="0.009 0.009 0.009"/>
      <geom name="shell" type="sphere" size="0.15" mass="0" friction="1 0.005 0.0001"/>
      <body name="yoke">
        <joint name="pitch" type="hinge" axis="0 1 0"/>
        <inertial pos="0 0 0" mass="0.0006" diaginertia="1.7e-7 1.7e-7 1.7e-7"/>
        <body name="pendulum">
          <joint name="roll" type="hinge" axis="1 0 0" range="-0.8 0.8" limited="true"/>
          <inertial pos="0 0 -0.1" mass="0.51" diaginertia="0.0017 0.0017 0.0017"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="pitch" joint="pitch" ctrlrange="-1 1"/>
    <motor name="roll" joint="roll" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
