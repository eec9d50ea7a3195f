"""A planar two-axis device: a five-bar pantograph simulated in MuJoCo, two motors with their
own drivers, sensors and velocity estimators, rendering pymunk worlds through a virtual
coupling (:mod:`haptics.planar.coupling`), in a two-axis loop (:mod:`haptics.planar.loop`),
recorded to Rerun with its world in 2-D (:mod:`haptics.planar.recording`)."""
