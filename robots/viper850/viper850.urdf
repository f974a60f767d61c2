<?xml version="1.0"?>
<!--
  Adept Viper s850, kinematics only, written for servod from the standard DH
  parameters with which ViSP models it (vpViper850; servod's built-in
  `viper850`, kinematics/src/viper850.rs):

    joint   a (m)   d (m)    alpha    theta
      1     0.075   0.335    -pi/2    q1
      2     0.365   0         0       q2
      3     0.090   0        -pi/2    q3 - pi
      4     0       0.405     pi/2    q4
      5     0       0        -pi/2    q5
      6     0       0         0       q6 - pi
    then d6 = 0.1816 m along z to the tool-changer flange.

  Row i is Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i). Since Rz(q + o) =
  Rz(q) Rz(o), joint i turns about the z axis of its frame and the origin of
  joint i+1 is Rz(o_i) Tz(d_i) Tx(a_i) Rx(alpha_i): xyz = (a cos o, a sin o, d),
  rpy = (alpha, 0, o). Base link `base_link` (ViSP's reference frame f), tip
  link `flange` (ViSP's end-effector frame e); `camera` is ViSP's default
  eMc of the PTGrey Flea2 (t = (-0.0456, -0.0013, 0.001) m,
  Rxyz = (0.15, 1.28, -90.8) deg, converted to URDF rpy).

  Limits: ViSP's software joint limits and its default maximum joint speed
  (0.7 rad/s). Effort is not modelled (servod commands velocities): 0.
  No inertials and no meshes: for kinematics, not for dynamics.
  Apache-2.0, as servod.
-->
<robot name="viper850">
  <link name="base_link"/>
  <link name="link1"/>
  <link name="link2"/>
  <link name="link3"/>
  <link name="link4"/>
  <link name="link5"/>
  <link name="link6"/>
  <link name="flange"/>
  <link name="camera"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="0.7" effort="0"/>
  </joint>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.075 0 0.335" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.3161255787892263" upper="0.7853981633974483" velocity="0.7" effort="0"/>
  </joint>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.365 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.5061454830783556" upper="4.468042885105484" velocity="0.7" effort="0"/>
  </joint>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <!-- theta3 offset -pi: (a3 cos(-pi), a3 sin(-pi), 0), rpy (alpha3, 0, -pi) -->
    <origin xyz="-0.09 0 0" rpy="-1.5707963267948966 0 -3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.3161255787892263" upper="3.3161255787892263" velocity="0.7" effort="0"/>
  </joint>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0 0 0.405" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" velocity="0.7" effort="0"/>
  </joint>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="0.7" effort="0"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="link6"/>
    <child link="flange"/>
    <!-- theta6 offset -pi, then d6 along z -->
    <origin xyz="0 0 0.1816" rpy="0 0 -3.141592653589793"/>
  </joint>
  <joint name="camera_joint" type="fixed">
    <parent link="flange"/>
    <child link="camera"/>
    <origin xyz="-0.0456 -0.0013 0.001" rpy="-0.02237458135408188 0.0023058466506813424 -1.5847555135699476"/>
  </joint>
</robot>
