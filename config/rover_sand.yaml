# Small rigid rover wheel in dry sand: rigid tyre on compliant terrain.
#
# Sources:
#  - Wheel: CMU single-wheel test bed, K10 mini smooth wheel (robomechanics/3d-terramechanics,
#    set_rover_params.m): radius 0.058 m, width 0.05 m, rigid, no grousers.
#  - Terrain normal stiffness: `tire-terrain fit cmu-pressing --variant rigid-on-compliant
#    --free k_f_perp --fold-by row --base-config config/rover_sand.yaml` on the three
#    large-box pressing tests of that wheel (rig compliance removed, a sinkage offset
#    per trial): 4389 N/m per rad (95 %: 4179..4610), load RMS 12.6 N, 3-fold
#    held-out RMS 12.3 N (training-mean baseline 81 N).
#  - Friction: tan(29 deg) = 0.55, the sand's angle of repose in set_soil_params.m.
#  - Tangential stiffness: not measured by a pressing test; 3.7e3, of the order of the normal one.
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
      k_f_perp: 4.39e3
      mu: 0.55
    wheel:
      joint_name: wheel_joint
      frame_id: wheel_hub
      start_height_m: 0.07
