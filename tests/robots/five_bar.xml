<mujoco model="five-bar">
  <!-- a planar five-bar (four hinges, one connect): the loop keeps two degrees of freedom,
       one driven (the crank); the connect pins two of the three passive hinges, and the
       third is a state of its own -->
  <compiler angle="radian"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="crank" pos="0 0 0.5">
      <joint name="crank" type="hinge" axis="0 1 0" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.01" mass="0.2" contype="0" conaffinity="0"/>
      <body name="c1" pos="0 0 0.2">
        <joint name="c1" type="hinge" axis="0 1 0" damping="0.05"/>
        <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" mass="0.15" contype="0" conaffinity="0"/>
        <body name="c2" pos="0.2 0 0">
          <joint name="c2" type="hinge" axis="0 1 0" damping="0.05"/>
          <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.01" mass="0.15" contype="0" conaffinity="0"/>
        </body>
      </body>
    </body>
    <body name="rocker" pos="0.4 0 0.5">
      <joint name="rocker" type="hinge" axis="0 1 0" damping="0.05"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.2" size="0.01" mass="0.2" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <equality><connect name="loop" body1="c2" body2="rocker" anchor="0.2 0 0"/></equality>
  <actuator><motor name="drive" joint="crank" gear="1" ctrlrange="-10 10"/></actuator>
</mujoco>
