<!-- Virtual wall: a slab whose face is at the wall angle, beside the handle's pointer.
     scenes/wall.py turns the body "wall" about the axis to the configured angle. -->
<mujoco model="wall">
  <worldbody>
    <body name="wall" pos="0 0 0">
      <geom name="wall_face" type="box" pos="0.025 0.006 0.006" size="0.015 0.004 0.01"
            rgba="0.25 0.45 0.85 0.8" contype="0" conaffinity="0" mass="0"/>
    </body>
  </worldbody>
</mujoco>
