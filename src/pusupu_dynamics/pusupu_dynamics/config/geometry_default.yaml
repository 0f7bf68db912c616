# Default geometry and inertial parameters of the 6PUS-UPU robot (pusupu_dynamics.geometry).
#
# Frame (REP-103, z up): origin O0 on the UPU axis at the height of the middle of the
# slider strokes (Dou 1.2 puts O0 at the centre of the circle through the stroke
# centres); z0 along the UPU axis pointing to the moving platform, x0 on the bisector
# of angle A5 O0 A4 (Dou 1.2). Dou's rig hangs the platform below a fixed top plate; we
# mirror it so that the base with the six vertical rails is below and the platform above.
#
# The papers give masses only. Lengths are a plausible laboratory-size choice; see the
# module pusupu_dynamics.calibration: the joint pair half-angle delta = 29.665 deg (in
# joint_angles_deg) was calibrated by `python -m pusupu_dynamics.calibration` so that the
# non-redundant peak branch force on Dou's circle is 660 N (Dou 3.2, Fig. 3).
#
# Angles: branch i (1..6) in this order; rails in pairs centred on 0, 120, 240 deg
# (pair (A4, A5) at 0 deg so that x0 bisects angle A5 O0 A4), platform joints likewise.
rail_radius_m: 0.42
rail_angles_deg: [130.0, 230.0, 250.0, -10.0, 10.0, 110.0]
joint_radius_m: 0.25
joint_angles_deg: [149.665, 210.335, 269.665, -29.665, 29.665, 90.335]
link_length_m: 0.45
home_height_m: 0.40
slider_min_m: -0.15
slider_max_m: 0.15
# UPU constraint branch: base universal joint on the axis at this height; platform-side
# universal joint this far below the platform centre, along -z1.
upu_base_joint_z_m: -0.30
upu_platform_joint_offset_m: 0.05
# Masses (Dou 3.2). Dou's "upper" UPU link (m_mu, attached to his fixed top plate) is
# our base-side link; his "lower" link (m_md, attached to the moving platform) is our
# platform-side link.
platform_mass_kg: 32.65
slider_mass_kg: 6.4
link_mass_kg: 5.8
upu_base_link_mass_kg: 4.18
upu_platform_link_mass_kg: 6.15
# Shapes for the inertias (not in the papers): the platform is a uniform disc of this
# radius and thickness; links and UPU links are uniform slender rods (transverse inertia
# m l^2 / 12 about the centre of mass, no axial inertia); sliders only translate.
platform_radius_m: 0.28
platform_thickness_m: 0.03
upu_base_link_length_m: 0.40
upu_base_link_com_m: 0.20
upu_platform_link_length_m: 0.40
upu_platform_link_com_m: 0.20
gravity_m_s2: 9.81
