<!-- Two-link planar arm of the paper's section 4.2 (eq. 29), in the x-z plane under gravity.
     q = 0 is the horizontal arm along +x; joint axes 0 -1 0 so that positive q lifts the
     link (gravity enters through cos q, as in G(q)). Explicit inertials give the paper's
     M(q) and C(q, qd) qd + G(q) exactly. Values: README.md beside this file. -->
<mujoco model="arm2">
  <compiler angle="radian" autolimits="true"/>
  <!-- RK4 at 2 ms, 5 substeps per Te = 0.01 s: see README.md (integrator study). -->
  <option timestep="0.002" integrator="RK4" gravity="0 0 -9.8">
    <flag contact="disable" energy="enable"/>
  </option>

  <default>
    <joint type="hinge" axis="0 -1 0" damping="0" armature="0" frictionloss="0"/>
    <geom contype="0" conaffinity="0"/>
  </default>

  <worldbody>
    <body name="base" pos="0 0 1.5">
      <geom name="base_geom" type="cylinder" size="0.08 0.06" zaxis="0 1 0" rgba="0.3 0.3 0.3 1"/>
      <body name="link1" pos="0 0 0">
        <joint name="shoulder"/>
        <!-- m1 = 1 kg, Lc1 = 0.5 m, I1 = 5 kg m^2 about the COM (the y axis) -->
        <inertial pos="0.5 0 0" mass="1" diaginertia="1e-6 5 5"/>
        <geom name="link1_geom" type="capsule" fromto="0 0 0 1 0 0" size="0.04" rgba="0.35 0.45 0.65 1"/>
        <body name="link2" pos="1 0 0">
          <joint name="elbow"/>
          <!-- m2 = 1 kg, Lc2 = 0.5 m, I2 = 2 kg m^2 -->
          <inertial pos="0.5 0 0" mass="1" diaginertia="1e-6 2 2"/>
          <geom name="link2_geom" type="capsule" fromto="0 0 0 1 0 0" size="0.035" rgba="0.85 0.55 0.2 1"/>
          <site name="tip" pos="1 0 0" size="0.05"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- gear 1: ctrl is the joint torque in N m; no ctrlrange by default -->
    <motor name="shoulder_torque" joint="shoulder" gear="1"/>
    <motor name="elbow_torque" joint="elbow" gear="1"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0" qvel="0 0"/>
  </keyframe>
</mujoco>
