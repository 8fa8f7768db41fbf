<!-- The 2-link arm of arm2_friction.xml driven by position servos (u is a setpoint in
     rad), each with gear 1 given explicitly (arm2_servo_gear.xml is the trap where they
     inherit the default motor's gear 50). Used by tests/test_onboarding.py. -->
<mujoco model="arm2_servo">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="RK4"/>
  <default>
    <joint damping="0.5" armature="0.02"/>
    <motor gear="50" ctrlrange="-1 1"/>
  </default>
  <worldbody>
    <body name="l1" pos="0 0 1">
      <joint name="shoulder" type="hinge" axis="0 -1 0" range="-2 2"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.04" mass="1"/>
      <body name="l2" pos="0 0 0.5">
        <joint name="elbow" type="hinge" axis="0 -1 0" range="-2.5 2.5"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.035" mass="0.6"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="p1" joint="shoulder" kp="40" kv="2" gear="1" ctrlrange="-1 1"/>
    <position name="p2" joint="elbow" kp="20" kv="1" gear="1" ctrlrange="-1 1"/>
  </actuator>
</mujoco>
