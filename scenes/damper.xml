<!-- Viscous region: an arc marking where the damper acts. scenes/damper.py turns the body
     "region" to the region's centre. -->
<mujoco model="damper">
  <worldbody>
    <body name="region" pos="0 0 0">
      <geom name="region_arc" type="box" pos="0.035 0 0" size="0.004 0.012 0.002"
            rgba="0.3 0.75 0.4 0.6" contype="0" conaffinity="0" mass="0"/>
    </body>
  </worldbody>
</mujoco>
