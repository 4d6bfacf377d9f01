# The default world of `robotinho simulate`: 40 s in front of the robot (global frame: x
# forward, y left, z up at the robot's feet; a person's z is the height of the face centre).
#
#   anna   stands 2 m ahead, a little left, swaying; speaks first, again later
#   ben    stands 1.5 m ahead, right; from 22 s he steps far to the right (about -62 deg,
#          outside the wide camera's 64 deg) and speaks there, so the robot must turn; back at 33 s
#   carla  walks slowly across from left to right at 2.6 m (0.07 m/s)
#
# Speech: anna 2-7 s, ben 6.5-10.5 s (overlapping anna), carla 12-16 s, anna 19.5-23 s,
# ben (to the side) 25.5-29 s, carla 30.5-35.3 s, anna 35-38.5 s (overlapping carla).
#
# Events: at the end of her turn (16 s) carla asks about the soccer trophy: the robot turns to
# it, points with its left arm and names it (an explanation lasts arbiter.explain_s, 3 s),
# then looks at people again before anna speaks at 19.5 s.
name: default
duration_s: 40.0
seed: 7
noise_level_db: -50.0  # the microphones' own white noise (dBFS RMS)
camera_latency_s: 0.03  # a frame's faces reach the pipeline this long after it was taken
# A typical room: 5 m ahead of the robot and 1.5 m behind it, 6 m wide, 2.8 m high, with a
# reverberation time of 0.4 s and a diffuse, pink-ish ambient noise (rt60_s 0 and
# ambient_noise_db null: the anechoic room of the direct sound only).
room: {width_m: 6.0, depth_m: 5.0, height_m: 2.8, behind_m: 1.5, rt60_s: 0.4,
       ambient_noise_db: -55.0}
people:
  - name: anna
    path:
      - [0.0, 2.0, 0.45, 1.55]
      - [10.0, 2.05, 0.55, 1.55]
      - [20.0, 1.95, 0.40, 1.55]
      - [30.0, 2.0, 0.50, 1.55]
      - [40.0, 2.0, 0.45, 1.55]
    speaking: [[2.0, 7.0], [19.5, 23.0], [35.0, 38.5]]
    skin: [150, 180, 225]
    voice_seed: 11
  - name: ben
    path:
      - [0.0, 1.5, -0.5, 1.45]
      - [22.0, 1.5, -0.55, 1.45]
      - [25.0, 0.9, -1.7, 1.45]
      - [30.0, 0.95, -1.75, 1.45]
      - [33.0, 1.5, -0.5, 1.45]
      - [40.0, 1.5, -0.5, 1.45]
    speaking: [[6.5, 10.5], [25.5, 29.0]]
    skin: [95, 125, 170]
    face_width_m: 0.16
    voice_seed: 22
  - name: carla
    path:
      - [0.0, 2.6, 1.4, 1.6]
      - [40.0, 2.6, -1.3, 1.6]
    speaking: [[12.0, 16.0], [30.5, 35.3]]
    skin: [120, 160, 205]
    face_width_m: 0.14
    voice_seed: 33
events:
  - {at_s: 16.0, ask: soccer trophy}
