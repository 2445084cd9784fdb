# Small rigid rover wheel in dry sand: rigid tyre on compliant terrain.
#
# Sources:
#  - Wheel: CMU single-wheel test bed, K10 mini smooth wheel (robomechanics/3d-terramechanics,
#    set_rover_params.m): radius 0.058 m, width 0.05 m, rigid, no grousers.
#  - Terrain normal stiffness: least-squares fit of the rigid-wheel load-deflection
#    law W = 2 k_f_perp R (sin phi0 - phi0 cos phi0) to the three large-box pressing
#    tests of that wheel (3.6e3 to 3.8e3 N/m per rad; `tire-terrain fit` refines it).
#  - Friction: tan(29 deg) = 0.55, the sand's angle of repose in set_soil_params.m.
#  - Tangential stiffness: not measured; set equal to the normal one.
/**:
  ros__parameters:
    rate_hz: 1000.0
    publish_divisor: 1
    wheels: [wheel]
    tire:
      variant: rigid-on-compliant
      radius_m: 0.058
      spokes: 360
      k_f_par: 3.7e3
      k_f_perp: 3.7e3
      mu: 0.55
    wheel:
      joint_name: wheel_joint
      frame_id: wheel_hub
      start_height_m: 0.07
