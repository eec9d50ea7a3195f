<!-- Steer-by-wire hand wheel: a rim and two spokes around the device's axis, and a lock
     marker at each end stop. scenes/steer_by_wire.py turns the markers to the lock angle. -->
<mujoco model="steer-by-wire">
  <worldbody>
    <body name="lock_left" pos="0 0 0">
      <geom name="lock_left_marker" type="box" pos="0.05 0 0" size="0.004 0.004 0.01"
            rgba="0.85 0.2 0.2 0.8" contype="0" conaffinity="0" mass="0"/>
    </body>
    <body name="lock_right" pos="0 0 0">
      <geom name="lock_right_marker" type="box" pos="0.05 0 0" size="0.004 0.004 0.01"
            rgba="0.85 0.2 0.2 0.8" contype="0" conaffinity="0" mass="0"/>
    </body>
    <body name="dashboard" pos="0 0 -0.02">
      <geom name="dash" type="cylinder" size="0.06 0.002" rgba="0.2 0.2 0.22 0.5"
            contype="0" conaffinity="0" mass="0"/>
    </body>
  </worldbody>
</mujoco>
