<!-- An underactuated two-link arm (an acrobot) in a vertical plane: two uniform links of
     1 m and 1 kg on frictionless hinges about y, the shoulder passive, the elbow driven by
     a motor limited to +-40 N m. q = 0 is both links upright (an unstable equilibrium).
     For scenarios/acrobot.toml: 4 states (q1, q2, q1', q2'), 1 input. -->
<mujoco model="acrobot">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable" energy="enable"/>
  </option>

  <default>
    <joint type="hinge" axis="0 1 0" damping="0" armature="0" frictionloss="0"/>
    <geom type="capsule" size="0.04" contype="0" conaffinity="0"/>
  </default>

  <worldbody>
    <light name="key" pos="0 -3 5" dir="0 0.4 -1" directional="true"/>
    <geom name="floor" type="plane" size="4 2 0.1" rgba="0.25 0.3 0.35 1"/>
    <geom name="post" type="cylinder" fromto="0 0.1 0 0 0.1 2.5" size="0.03" rgba="0.5 0.5 0.5 1"/>
    <camera name="side" pos="0 -6 2.5" xyaxes="1 0 0 0 0 1"/>
    <body name="upper" pos="0 0 2.5">
      <joint name="shoulder"/>
      <!-- uniform rod: 1 kg, COM at 0.5 m, I = m L^2 / 12 = 1/12 kg m^2 about the COM -->
      <inertial pos="0 0 0.5" mass="1" diaginertia="0.08333333333333333 0.08333333333333333 1e-6"/>
      <geom name="upper_link" fromto="0 0 0 0 0 1" rgba="0.35 0.45 0.65 1"/>
      <body name="lower" pos="0 0 1">
        <joint name="elbow"/>
        <inertial pos="0 0 0.5" mass="1" diaginertia="0.08333333333333333 0.08333333333333333 1e-6"/>
        <geom name="lower_link" fromto="0 0 0 0 0 1" rgba="0.85 0.55 0.2 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="elbow_torque" joint="elbow" gear="1" ctrlrange="-40 40"/>
  </actuator>
</mujoco>
