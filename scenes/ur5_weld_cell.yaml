# UR5 weld cell for paths/ur5_weld_seam.csv (the seam runs along +y at x = 0.45 m, z = 0.25 m, torch
# down): the floor under the robot, the workpiece plate under the seam and a clamp fixture beside it.
# Boxes use the keys of the TORM/CppFlow problems: size_x, size_y, size_z [m], pose x, y, z [m] (the
# box's centre), roll, pitch, yaw [rad].
obstacles:
  - name: floor
    type: box
    size_x: 2.0
    size_y: 2.0
    size_z: 0.02
    z: -0.011
  - name: workpiece
    type: box
    size_x: 0.3
    size_y: 0.5
    size_z: 0.15
    x: 0.45
    z: 0.075
  - name: clamp
    type: box
    size_x: 0.1
    size_y: 0.12
    size_z: 0.3
    x: 0.635
    y: 0.0
    z: 0.15
  - name: torch_stand
    type: cylinder
    radius: 0.04
    length: 0.5
    x: 0.1
    y: -0.45
    z: 0.25
