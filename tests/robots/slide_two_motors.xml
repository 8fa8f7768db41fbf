<!-- A 2 kg block on a vertical slide (gravity 19.62 N) driven by two motors of
     ctrlrange +-100 and +-5 N: only a holding input that gives the strong motor most of
     the load stays inside both ranges. Used by tests/test_onboarding.py. -->
<mujoco model="slide_two_motors">
  <compiler angle="radian"/>
  <option timestep="0.002"/>
  <worldbody>
    <body name="block" pos="0 0 1">
      <joint name="z" type="slide" axis="0 0 1" range="-0.5 0.5" damping="1"/>
      <geom type="box" size="0.1 0.1 0.1" mass="2"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="big" joint="z" gear="1" ctrlrange="-100 100"/>
    <motor name="small" joint="z" gear="1" ctrlrange="-5 5"/>
  </actuator>
</mujoco>
