<!-- A 2-link arm on position servos whose joint ranges exclude 0 (init's state is then
     qpos - offset, mid-range) and whose force is capped (forcerange): at u = 0 both
     servos pull towards qpos 0 far outside the range and saturate, so the model
     linearized at u = 0 has no input gain. Used by tests/test_baselines.py. -->
<mujoco model="arm2_servo_capped">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="RK4"/>
  <default>
    <joint damping="0.5" armature="0.02"/>
  </default>
  <worldbody>
    <body name="l1" pos="0 0 1">
      <joint name="shoulder" type="hinge" axis="0 -1 0" range="0.5 2.5"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.04" mass="1"/>
      <body name="l2" pos="0 0 0.5">
        <joint name="elbow" type="hinge" axis="0 -1 0" range="0.2 1.4"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.4" size="0.035" mass="0.6"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="p1" joint="shoulder" kp="40" kv="2" ctrlrange="0.5 2.5" forcerange="-8 8"/>
    <position name="p2" joint="elbow" kp="20" kv="1" ctrlrange="0.2 1.4" forcerange="-4 4"/>
  </actuator>
</mujoco>
