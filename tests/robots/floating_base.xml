<!-- A hand-written floating robot: a 5 kg base on a free joint, 1 m above a floor, carrying
     an arm on a vertical hinge (the actuated joint: gravity does not act on it) and a
     passive damped tail. The base falls to the floor while the arm can settle: the case of a
     fallen robot whose state joints settle; a keyframe turns the arm to 0.3 rad and the
     tail to 0.5. Used by tests/test_outside.py, tests/test_file_keys.py and
     tests/test_keyframes.py. -->
<mujoco model="floating_base">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="RK4"/>
  <worldbody>
    <geom name="floor" type="plane" size="2 2 0.1"/>
    <body name="base" pos="0 0 1">
      <freejoint name="root"/>
      <geom name="base" type="box" size="0.2 0.2 0.1" mass="5"/>
      <body name="link" pos="0 0 0.12">
        <joint name="arm" type="hinge" axis="0 0 1" damping="0.1"/>
        <geom name="link" type="capsule" fromto="0 0 0 0.4 0 0" size="0.03" mass="1"/>
      </body>
      <body name="tail" pos="-0.2 0 0">
        <joint name="tail" type="hinge" axis="0 0 1" damping="0.5"/>
        <geom name="tail" type="capsule" fromto="0 0 0 -0.2 0 0" size="0.02" mass="0.2"/>
      </body>
    </body>
  </worldbody>
  <keyframe>
    <key name="tail_out" qpos="0 0 1 1 0 0 0 0.3 0.5"/>
  </keyframe>
  <actuator>
    <motor name="arm_motor" joint="arm" gear="1" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
