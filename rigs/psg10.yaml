# The 10-finger passive spine gripper (PSG) of the SureGrip paper (paper 000, Fig. 2 and 4).
# Section frame: u along the section from the gripper centre O, v downward from O into the surface.
# The pivot 30 mm from the axis in the palm plane with a 47.41 mm finger puts the spine tips on the
# paper's CAD contacts on its 60° truncated cone (h 61 mm, base Ø135 mm): u = ±53.9 mm, v = 40.94 mm.
gripper:
  name: PSG-10
  finger_count: 10
  first_finger_deg: 18.0          # f1 is 18° above horizontal; fingers numbered counter-clockwise
  upper_fingers: [1, 2, 3, 4, 5]  # the upper half for a downward pull
  pivot_radius_mm: 30.0
  pivot_drop_mm: 0.0
  finger_length_mm: 47.41         # l_r, pivot to spine tip
  open_deg: 0.0                   # tip sweep: 0° points outward, 90° straight at the wall
  closed_deg: 120.0
  palm_clearance_mm: 3.5          # O sits this far above the highest point under the gripper
  # Spine-surface contact (eqs. 2-4): theta_s,min(theory) = alpha + atan(1/mu_s).
  # The paper gives neither value; these are assumptions to replace with your gripper's.
  spine_angle_deg: 18.0           # alpha
  friction_coefficient: 1.15      # mu_s, spine on #40 sandpaper (assumed)
  spring:                         # eq. (1); placeholder values, not from the paper
    n_springs: 2
    stiffness_N_mm: 0.25
    stretched_mm: 22.0
    unstretched_mm: 14.0
    lever_arm_mm: 12.0
