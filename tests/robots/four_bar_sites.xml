<mujoco model="four-bar, its loop closed between two sites">
  <!-- a planar four-bar linkage in a vertical plane: the crank (driven) and the rocker hinge
       on the ground 0.4 m apart, the coupler joins them; the loop is closed by a connect
       equality between the coupler's end and the rocker's tip. Only the crank is a state:
       the coupler and rocker angles follow from it -->
  <compiler angle="radian"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="crank" pos="0 0 0.5">
      <joint name="crank" type="hinge" axis="0 1 0" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.01" mass="0.2" contype="0" conaffinity="0"/>
      <body name="coupler" pos="0 0 0.2">
        <joint name="coupler" type="hinge" axis="0 1 0" damping="0.05"/>
        <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.01" mass="0.3" contype="0" conaffinity="0"/>
        <site name="coupler_end" pos="0.4 0 0"/>
      </body>
    </body>
    <body name="rocker" pos="0.4 0 0.5">
      <joint name="rocker" type="hinge" axis="0 1 0" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.01" mass="0.2" contype="0" conaffinity="0"/>
      <site name="rocker_tip" pos="0 0 0.2"/>
    </body>
  </worldbody>
  <equality>
    <connect name="loop" site1="coupler_end" site2="rocker_tip"/>
  </equality>
  <actuator>
    <motor name="drive" joint="crank" gear="1" ctrlrange="-10 10"/>
  </actuator>
</mujoco>
