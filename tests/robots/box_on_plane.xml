<!-- A box (half size 0.25 m) on a vertical slide, resting exactly on a plane at qpos = 0
     (distance 0: its centre at 0.25 m), gravity off so that every height is an
     equilibrium. Used by tests/test_operating_checks.py (a contact at a rule's operating
     point, distance 0 included; lifted clear of the plane, none). -->
<mujoco model="box_on_plane">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="RK4" gravity="0 0 0"/>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <body name="box" pos="0 0 0.25">
      <joint name="lift" type="slide" axis="0 0 1" damping="1"/>
      <geom name="box" type="box" size="0.25 0.25 0.25" mass="1"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="lift" gear="1" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
