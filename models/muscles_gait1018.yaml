# FES muscles of gait10dof18musc.osim (model gait10dof18musc.osim): the right leg's (one entry
# per muscle; both legs use it). Written by hapc model import (sha256 5131d69cd1fc934a...); do
# not edit.
# Units: SI (N, m, kg, s); angles in degrees (angles_deg) or radians (_rad).
# The model family: OpenSim's gait10dof18musc by Ajay Seth et al. (based on Delp et al.
# 1990), github.com/opensim-org/opensim-models, CC BY 3.0.
# Sign convention (ours): hip flexion +, knee flexion + (= -OpenSim knee_angle).
# Moment arms are OpenSim's computeMomentArm about OUR coordinates (knee: -(OpenSim's));
# mtu_length_m is OpenSim's getLength at our angle; r = -dL/dq holds in both conventions.
# Positive moment arm = flexor (hip or knee), negative = extensor. Sweeps are sorted
# ascending by angle. Each joint's sweep was computed with every other coordinate at 0:
# for the biarticular rect_fem and hamstrings the hip sweep has knee = 0 and the knee
# sweep has hip = 0.
# Muscle model in the source: Millard2012EquilibriumMuscle; max contraction velocity is in
# optimal fibre lengths per second.
# path_points: the muscle's path at the default pose, each point in its body's frame
# (m): the fixed points, the moving points at their coordinate's 0; the conditional
# points (on the path in part of a coordinate's range only) are left out. Drawn by
# hapc_drake/animation (the bodies' frames are those of leg_h3.sdf).
muscles:
  iliopsoas:
    max_isometric_force_n: 2342.0
    optimal_fiber_length_m: 0.1
    tendon_slack_length_m: 0.16
    pennation_angle_rad: 0.13962634
    max_contraction_velocity_lopt_per_s: 10.0
    joints:
      - joint: hip
        angles_deg: [-30.0, -15.0, 0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 120.0]
        mtu_length_m: [0.2791351, 0.270567, 0.2609455, 0.2504641, 0.2393717, 0.2280775, 0.2167588, 0.2054573, 0.1958808, 0.1945105, 0.2030548]
        moment_arm_m: [0.0305024, 0.0348512, 0.0385297, 0.0413883, 0.0431152, 0.0425582, 0.0436824, 0.0417983, 0.0272734, -0.0192288, -0.0403776]
    path_points:
      - {body: pelvis, location_m: [-0.0647, 0.0887, 0.0289]}
      - {body: pelvis, location_m: [-0.0238, -0.057, 0.0759]}
      - {body: femur_r, location_m: [0.0016, -0.0507, 0.0038]}
      - {body: femur_r, location_m: [-0.0188, -0.0597, 0.0104]}
  glut_max:
    max_isometric_force_n: 1944.0
    optimal_fiber_length_m: 0.147
    tendon_slack_length_m: 0.127
    pennation_angle_rad: 0.0
    max_contraction_velocity_lopt_per_s: 10.0
    joints:
      - joint: hip
        angles_deg: [-30.0, -15.0, 0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 120.0]
        mtu_length_m: [0.1793639, 0.1945666, 0.2095069, 0.2235493, 0.2362976, 0.2474591, 0.2568027, 0.2641457, 0.2693489, 0.2723153, 0.2729901]
        moment_arm_m: [-0.0572469, -0.0581037, -0.0556528, -0.0513773, -0.0458284, -0.0392927, -0.0319715, -0.0240366, -0.0156509, -0.0069756, 0.001828]
    path_points:
      - {body: pelvis, location_m: [-0.1349, 0.0176, 0.0563]}
      - {body: pelvis, location_m: [-0.1376, -0.052, 0.0914]}
      - {body: femur_r, location_m: [-0.0426, -0.053, 0.0293]}
      - {body: femur_r, location_m: [-0.0156, -0.1016, 0.0419]}
  vasti:
    max_isometric_force_n: 5000.0
    optimal_fiber_length_m: 0.087
    tendon_slack_length_m: 0.136
    pennation_angle_rad: 0.05235988
    max_contraction_velocity_lopt_per_s: 10.0
    joints:
      - joint: knee
        angles_deg: [-10.0, 0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0]
        mtu_length_m: [0.1745332, 0.1820454, 0.1900911, 0.1980393, 0.2059514, 0.2135589, 0.2207902, 0.2275663, 0.233801, 0.2394012, 0.2443995, 0.2490397, 0.2532456, 0.2570132]
        moment_arm_m: [-0.0370046, -0.0487187, -0.0449083, -0.0457869, -0.0446823, -0.042537, -0.0402242, -0.0373384, -0.0340297, -0.029974, -0.0276967, -0.0253886, -0.022802, -0.0204604]
    path_points:
      - {body: femur_r, location_m: [0.029, -0.1924, 0.031]}
      - {body: femur_r, location_m: [0.0335, -0.2084, 0.0285]}
      - {body: tibia_r, location_m: [0.0554632, 0.0252923, 0.0018]}
  bifemsh:
    max_isometric_force_n: 804.0
    optimal_fiber_length_m: 0.173
    tendon_slack_length_m: 0.089
    pennation_angle_rad: 0.40142573
    max_contraction_velocity_lopt_per_s: 10.0
    joints:
      - joint: knee
        angles_deg: [-10.0, 0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0]
        mtu_length_m: [0.249295, 0.2462508, 0.2421739, 0.2371503, 0.2316798, 0.2259619, 0.2200795, 0.2142155, 0.2085929, 0.2034164, 0.1988935, 0.1952352, 0.1926304, 0.1912228]
        moment_arm_m: [0.0145639, 0.0203611, 0.0263895, 0.0304753, 0.0321212, 0.033352, 0.0338613, 0.0331125, 0.0311301, 0.0279904, 0.0236336, 0.0181047, 0.0116056, 0.0044431]
    path_points:
      - {body: femur_r, location_m: [0.005, -0.2111, 0.0234]}
      - {body: tibia_r, location_m: [-0.0301, -0.036, 0.02943]}
      - {body: tibia_r, location_m: [-0.0234, -0.0563, 0.0343]}
  rect_fem:
    max_isometric_force_n: 1169.0
    optimal_fiber_length_m: 0.114
    tendon_slack_length_m: 0.31
    pennation_angle_rad: 0.08726646
    max_contraction_velocity_lopt_per_s: 10.0
    joints:
      - joint: hip
        angles_deg: [-30.0, -15.0, 0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 120.0]
        mtu_length_m: [0.4277028, 0.4203138, 0.4103237, 0.3982473, 0.3847533, 0.3706591, 0.3569114, 0.3445423, 0.33459, 0.327978, 0.3253693]
        moment_arm_m: [0.0227487, 0.0334698, 0.0425208, 0.0493104, 0.0532547, 0.0538116, 0.0505512, 0.0432728, 0.0321596, 0.0179217, 0.0018287]
      - joint: knee
        angles_deg: [-10.0, 0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0]
        mtu_length_m: [0.4026122, 0.4103237, 0.4188084, 0.427458, 0.4362148, 0.4446357, 0.4525617, 0.4598693, 0.4664392, 0.4721528, 0.4770482, 0.4815417, 0.4855659, 0.4890974]
        moment_arm_m: [-0.0383602, -0.0497196, -0.0483681, -0.0503606, -0.0495643, -0.0469101, -0.0437727, -0.0398492, -0.0353348, -0.0299519, -0.0269322, -0.0244621, -0.0216282, -0.0189007]
    path_points:
      - {body: pelvis, location_m: [-0.0295, -0.0311, 0.0968]}
      - {body: tibia_r, location_m: [0.0617576, 0.020984, 0.0014]}
  hamstrings:
    max_isometric_force_n: 2700.0
    optimal_fiber_length_m: 0.109
    tendon_slack_length_m: 0.326
    pennation_angle_rad: 0.0
    max_contraction_velocity_lopt_per_s: 10.0
    joints:
      - joint: hip
        angles_deg: [-30.0, -15.0, 0.0, 15.0, 30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 120.0]
        mtu_length_m: [0.397094, 0.4067949, 0.4201966, 0.436078, 0.4531476, 0.4701744, 0.4860651, 0.4999003, 0.5109468, 0.5186582, 0.5226714]
        moment_arm_m: [-0.0286335, -0.0448452, -0.0567466, -0.0637477, -0.065866, -0.0635112, -0.0572989, -0.0479275, -0.0361139, -0.022566, -0.0079764]
      - joint: knee
        angles_deg: [-10.0, 0.0, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0]
        mtu_length_m: [0.424599, 0.4201966, 0.4150329, 0.4092806, 0.4032583, 0.3972058, 0.3913045, 0.3857311, 0.3806672, 0.3762944, 0.3727818, 0.3702702, 0.368861, 0.3686082]
        moment_arm_m: [0.0228198, 0.0275222, 0.0315178, 0.034027, 0.0347776, 0.0344126, 0.0330444, 0.0306482, 0.0272046, 0.0227407, 0.0173756, 0.0113079, 0.004788, -0.0018911]
    path_points:
      - {body: pelvis, location_m: [-0.12596, -0.10257, 0.06944]}
      - {body: tibia_r, location_m: [-0.0301, -0.036, 0.02943]}
      - {body: tibia_r, location_m: [-0.0234, -0.0563, 0.0343]}
