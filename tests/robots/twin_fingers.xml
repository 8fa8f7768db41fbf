<mujoco model="twin fingers">
  <!-- a parallel gripper's two fingers on slides, the right one slaved to the left by a
       joint equality (right = left), one motor on the left: the right finger is no state,
       and every pose has it where the equality puts it -->
  <option timestep="0.002" gravity="0 0 0"/>
  <worldbody>
    <body name="palm" pos="0 0 0.5">
      <geom type="box" size="0.05 0.02 0.02" mass="0.5"/>
      <body name="left" pos="-0.03 0 -0.05">
        <joint name="left" type="slide" axis="-1 0 0" range="-0.02 0.03" damping="2"/>
        <geom type="box" size="0.005 0.01 0.03" mass="0.05" contype="0" conaffinity="0"/>
      </body>
      <body name="right" pos="0.03 0 -0.05">
        <joint name="right" type="slide" axis="1 0 0" range="-0.02 0.03" damping="2"/>
        <geom type="box" size="0.005 0.01 0.03" mass="0.05" contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint name="twin" joint1="right" joint2="left" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>
    <motor name="squeeze" joint="left" gear="1" ctrlrange="-5 5"/>
  </actuator>
</mujoco>
