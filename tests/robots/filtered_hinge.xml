<mujoco model="filtered hinge">
  <!-- a pendulum driven through a first-order filter (its force follows data.act) -->
  <worldbody>
    <body>
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 0.5" size="0.02" mass="1"/>
    </body>
  </worldbody>
  <actuator>
    <general name="slow" joint="hinge" dyntype="filter" dynprm="0.05" gainprm="1"/>
  </actuator>
</mujoco>
