# Rear tractor tyre 18.4R38 on tilled loam, compliant tyre on compliant terrain.
# This is the bundled default configuration (`tire-terrain demo`, `ros2 run ... --params-file`).
#
# Sources:
#  - Geometry from the size designation 18.4R38: rim 38 in (0.965 m), section
#    width 18.4 in (0.467 m), aspect ~0.85 -> overall diameter ~1.76 m, R = 0.88 m.
#  - Radial stiffness: a radial tractor tyre at ~110 kPa deflects ~50 mm under
#    its ~22 kN rated load on hard ground (tyre data books); the distributed
#    k_w_perp below gives 49 mm at 22 kN on rigid ground in this model.
#  - Circumferential stiffness: half the radial one, as typical of radial carcasses.
#  - Terrain: loam with friction angle ~33 deg (mu = tan 33 = 0.65); normal and
#    tangential stiffnesses so that the tyre sinks ~20-30 mm at rated load.
#  Stiffnesses are distributed per radian of circumference [N/m per rad].
/**:
  ros__parameters:
    rate_hz: 1000.0
    publish_divisor: 1
    wheels: [rear_left, rear_right]
    tire:
      variant: compliant-on-compliant
      radius_m: 0.88
      spokes: 360
      k_w_par: 5.0e5
      k_w_perp: 1.0e6
      k_f_par: 8.0e5
      k_f_perp: 1.5e6
      mu: 0.65
      c1: 0.0
      c2: 0.0
    rear_left:
      joint_name: rear_left_wheel_joint
      frame_id: rear_left_hub
      start_height_m: 0.9
    rear_right:
      joint_name: rear_right_wheel_joint
      frame_id: rear_right_hub
      start_height_m: 0.9
