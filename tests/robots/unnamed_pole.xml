<mujoco model="unnamed pole">
  <!-- a cart with a pole whose hinge, bodies and motor have no names (as in MuJoCo's own
       slider-crank and Gymnasium's swimmer): files name them by index, #K -->
  <option timestep="0.002"/>
  <worldbody>
    <body pos="0 0 1">
      <joint name="cart" type="slide" axis="1 0 0" damping="0.1"/>
      <geom type="box" size="0.1 0.1 0.1" mass="1"/>
      <body pos="0 0 0.1">
        <joint type="hinge" axis="0 1 0"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.02" mass="0.2"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="cart" gear="1" ctrlrange="-20 20"/>
  </actuator>
</mujoco>
