# Human-like gaze profile for Robotinho: the paper's controller (Eq. 1-5) with its
# parameters fitted to published human/monkey eye-head-torso relations
# (docs/human_gaze.md) by `robotinho experiment human --fit`, within the servos' top
# speeds. Use: robotinho simulate --config config/profiles/human_like.yaml
# fit cost 3.537 (the paper's profile: 4.775); lower is nearer.
gaze:
  a: 0.1
  eta: 0.1
  inertia_exponent: 0.4
  yaw:
    joints:
      - {name: eye, max_speed_rad_s: 5}
      - {name: neck, max_speed_rad_s: 6}
  pitch:
    joints:
      - {name: eye, max_speed_rad_s: 5}
      - {name: neck, max_speed_rad_s: 6}
