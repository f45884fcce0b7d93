# Cornell Ranger, Table I of Kelly & Ruina (2015), SI units.
# Disturbance half-widths are 5 % of each range, as Table I states
# (speed error 0.05 * speed_max = 0.128 rad/s).
name: ranger-paper
walker:
  mass: 9.91            # kg
  gravity: 9.81         # m/s^2
  leg_length: 0.96      # m
limits:
  push_off_max: 12.164766188036664    # kg m/s = 0.4 m sqrt(g l)
  step_angle_max: 0.5235987755982988  # rad = 30 deg
  speed_max: 2.5573423705088847       # rad/s = 0.8 sqrt(g/l)
disturbance:            # half-widths of the box D
  leg_length: 0.048                   # m = 0.05 l
  push_off: 0.6082383094018332        # kg m/s = 0.05 p_max
  step_angle: 0.02617993877991494     # rad = 0.05 phi_max
  speed: 0.12786711852544425          # rad/s = 0.05 speed_max
# The paper's slow, medium and fast targets: 0.2, 0.4, 0.6 sqrt(g/l).
targets: [0.6393355926272212, 1.2786711852544423, 1.9180067778816634]
table_points: 50          # nodes of the paper's NLP tables (ipwalk nlp)
verify:
  cells: 1000             # true-speed cells of the certified verifier
engine:                   # the design engine of ipwalk design and ipwalk limits
  step_angle_steps: 128   # commanded step angles on its grid
  measured_pieces: 8      # measured-speed pieces per speed error dw
  max_nodes: 100          # most nodes of a designed table
