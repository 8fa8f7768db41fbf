<!-- A hand-written 2-link arm held horizontal at q = 0 (not an equilibrium: gravity), with
     damping, armature, frictionloss 0.1 on both joints, gear 50 and joint ranges: the
     kind of model MuJoCo Menagerie ships. Used by tests/test_onboarding.py. -->
<mujoco model="arm2_gravity">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="RK4"/>
  <default>
    <joint damping="0.5" armature="0.02" frictionloss="0.1"/>
    <motor gear="50" ctrlrange="-1 1"/>
  </default>
  <worldbody>
    <body name="l1" pos="0 0 1">
      <joint name="shoulder" type="hinge" axis="0 -1 0" range="-2 2"/>
      <geom type="capsule" fromto="0 0 0 0.5 0 0" size="0.04" mass="1"/>
      <body name="l2" pos="0.5 0 0">
        <joint name="elbow" type="hinge" axis="0 -1 0" range="-2.5 2.5"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.035" mass="0.6"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="m1" joint="shoulder"/>
    <motor name="m2" joint="elbow"/>
  </actuator>
</mujoco>
