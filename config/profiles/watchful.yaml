# A watchful Robotinho: the arbiter glances at the others while someone speaks too, as the
# first version did. People who walk about out of view stay tracked (in the bundled room the
# main job's MOTA is 0.999 with this profile, 0.974 without), at the cost of looking away from
# the one who speaks (bench av's turns away). Use: robotinho simulate --config config/profiles/watchful.yaml
attention:
  arbiter:
    glance_during_speech: true
