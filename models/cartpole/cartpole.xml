<!-- Cart-pole of the paper's section 4.1 (eq. 28, sign corrected: - a cos(x1) u).
     Cart of mass M on a frictionless slider along x; a uniform pole of mass m and length 2l
     on a frictionless hinge about y. Angle 0 is upright; a positive angle tilts the pole
     toward +x, and a positive force pushes the cart toward +x (which makes that pole fall
     back), as in eq. (28) with "- a cos(x1) u". Values: README.md beside this file. -->
<mujoco model="cartpole">
  <compiler angle="radian" autolimits="true"/>
  <!-- RK4 at 2 ms, 5 substeps per Te = 0.01 s: see README.md (integrator study). -->
  <option timestep="0.002" integrator="RK4" gravity="0 0 -9.8">
    <flag contact="disable" energy="enable"/>
  </option>

  <default>
    <joint damping="0" armature="0" frictionloss="0"/>
    <geom contype="0" conaffinity="0"/>
  </default>

  <worldbody>
    <body name="cart" pos="0 0 0.6">
      <joint name="cart_slide" type="slide" axis="1 0 0"/>
      <!-- explicit inertial: M = 8 kg (diagonal inertia irrelevant for a slide joint) -->
      <inertial pos="0 0 0" mass="8" diaginertia="0.1 0.1 0.1"/>
      <geom name="cart_box" type="box" size="0.25 0.15 0.1" rgba="0.35 0.45 0.65 1"/>
      <body name="pole" pos="0 0 0">
        <joint name="pole_hinge" type="hinge" axis="0 1 0"/>
        <!-- uniform rod: m = 2 kg, COM at l = 0.5 m, I = m (2l)^2 / 12 = 0.1666667 kg m^2 -->
        <inertial pos="0 0 0.5" mass="2" diaginertia="0.16666666666666666 0.16666666666666666 1e-6"/>
        <geom name="pole_rod" type="capsule" fromto="0 0 0 0 0 1" size="0.03" rgba="0.85 0.55 0.2 1"/>
        <site name="pole_tip" pos="0 0 1" size="0.04"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- gear 1: ctrl is the force u in N; no ctrlrange (actuator limits are a mismatch factor) -->
    <motor name="cart_force" joint="cart_slide" gear="1"/>
  </actuator>

  <keyframe>
    <key name="home" qpos="0 0" qvel="0 0"/>
  </keyframe>
</mujoco>
