<mujoco model="cart with a free wheel">
  <!-- a driven cart carrying a wheel that spins freely about a vertical axle: the wheel's
       spin is in the actuated chain but no force on the cart can change it -->
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="cart" pos="0 0 0.5">
      <joint name="slide" type="slide" axis="1 0 0" damping="0.5"/>
      <geom type="box" size="0.2 0.1 0.05" mass="1"/>
      <body name="wheel" pos="0 0 0.1">
        <joint name="spin" type="hinge" axis="0 0 1" damping="0.01"/>
        <geom type="cylinder" size="0.08 0.01" mass="0.3"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="push" joint="slide" gear="1" ctrlrange="-5 5"/>
  </actuator>
</mujoco>
