<!-- One hinge about the vertical (gravity does not act on it) with frictionloss 0.5 N m,
     driven by the motor "drive" with gear 4 and gain 1; a second motor, "spare" (gear
     100), acts on the same hinge but is left out of the scenarios' inputs. Used by
     tests/test_operating_checks.py: the force the PDC law applies inside the settle band
     is band x 4 x (|K_1| + |K_2|), by hand. -->
<mujoco model="hinge_friction">
  <compiler angle="radian"/>
  <option timestep="0.002" integrator="RK4"/>
  <worldbody>
    <body name="rotor" pos="0 0 0.5">
      <joint name="hinge" type="hinge" axis="0 0 1" damping="0.05" frictionloss="0.5"/>
      <geom name="rotor" type="capsule" fromto="0 0 0 0.3 0 0" size="0.03" mass="1"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="spare" joint="hinge" gear="100" ctrlrange="-1 1"/>
    <motor name="drive" joint="hinge" gear="4" ctrlrange="-10 10"/>
  </actuator>
</mujoco>
