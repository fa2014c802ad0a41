# A fixture box whose vertical edge at (0.83, -0.72) the elbow-down posture of planar2r_elbow.urdf meets
# while its tip follows the line x = 1.5 upwards.
obstacles:
  - name: fixture
    type: box
    size_x: 0.5
    size_y: 0.5
    size_z: 0.4
    x: 1.08
    y: -0.97
