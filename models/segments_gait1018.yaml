# Right-leg segments and joint centres of gait10dof18musc.osim (model gait10dof18musc.osim).
# Written by hapc model import (sha256 5131d69cd1fc934a...); do not edit.
# Units: SI (m, kg); angles in degrees. The model family: OpenSim's gait10dof18musc by
# Ajay Seth et al. (based on Delp et al. 1990), CC BY 3.0.
# Frames (OpenSim): x anterior, y superior, z right (lateral for the right leg).
# com_m is in the segment frame; inertia_kgm2 is about the COM, axes of the segment
# frame (parallel to the pelvis's at zero angles). femur frame origin = hip centre;
# tibia frame origin = knee centre (tibia origin at knee angle 0). The foot lumps
# talus + calcn + toes welded at ankle angle 0: its com_m is relative to the TIBIA
# origin (com_rel_ankle_m relative to the ankle centre), inertia by the parallel-axis
# theorem.
# Products of inertia about the COM (xy, xz, yz; not listed below): femur 0, 0, 0; tibia 0, 0,
# 0; foot 0.000645, 0.000309, -7.07e-05.
# knee_in_femur_m is the knee centre at knee angle 0; the model's knee translates
# slightly with angle (knee_tibia_origin_in_femur, our knee flexion +).
#
# segment   mass kg     com x     com y     com z       Ixx       Iyy       Izz  frame of com
# femur      9.3014   0.00000  -0.17000   0.00000  0.133900  0.035100  0.141200  femur (origin = hip centre)
# tibia      3.7075   0.00000  -0.18670   0.00000  0.050400  0.005100  0.051100  tibia (origin = knee centre)
# foot       1.5666   0.06364  -0.44478   0.00514  0.002701  0.007959  0.008155  tibia origin, ankle at 0
# hip centre in pelvis frame (m):            [-0.07070, -0.06610, 0.08350]
# knee centre (tibia origin) in femur, q=0:  [-0.00450, -0.39582, 0.00000]
# ankle centre in tibia frame (m):           [0.00000, -0.43000, 0.00000]
# foot COM relative to ankle centre (m):     [0.06364, -0.01478, 0.00514]
model_total_mass_kg: 75.1646
segments:
  femur:
    source_bodies: [femur_r]
    mass_kg: 9.3014
    com_m: [0.0, -0.17, 0.0]
    inertia_kgm2: {ixx: 0.1339, iyy: 0.0351, izz: 0.1412}
  tibia:
    source_bodies: [tibia_r]
    mass_kg: 3.7075
    com_m: [0.0, -0.1867, 0.0]
    inertia_kgm2: {ixx: 0.0504, iyy: 0.0051, izz: 0.0511}
  foot:
    source_bodies: [talus_r, calcn_r, toes_r]
    mass_kg: 1.5666
    com_m: [0.06363868122, -0.4447819929, 0.005144197625]
    com_frame: tibia
    com_rel_ankle_m: [0.06363868122, -0.01478199285, 0.005144197625]
    inertia_kgm2: {ixx: 0.002700738206, iyy: 0.007959214948, izz: 0.008154751602}
joints:
  hip_in_pelvis_m: [-0.0707, -0.0661, 0.0835]
  knee_in_femur_m: [-0.004499856518, -0.3958206964, 0.0]
  ankle_in_tibia_m: [0.0, -0.43, 0.0]
  knee_tibia_origin_in_femur:
    knee_flexion_deg: [-10.0, 0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0]
    x_m: [-0.0051757, -0.0044999, -0.0031, -0.001, 0.0007577, 0.00212, 0.0032814, 0.0041, 0.0043881, 0.00411, 0.0032588, 0.00179, -0.0003481, -0.0031999]
    y_m: [-0.395218, -0.3958207, -0.3966, -0.3976, -0.399, -0.4008251, -0.4030141, -0.4054961, -0.4082, -0.4110552, -0.4139922, -0.4169415, -0.4198339, -0.4225999]
