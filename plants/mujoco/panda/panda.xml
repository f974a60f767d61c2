<!-- Franka Emika Panda for servod's MuJoCo plant, derived by plants/mujoco/make_model.py
     from the URDF and collision meshes of example-robot-data 6.0.0 (Apache-2.0, see LICENSE).
     Do not edit by hand: rerun the script. -->
<mujoco model="panda">
  <compiler angle="radian" />
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable" />
  </option>
  <asset>
    <mesh name="link0" content_type="model/stl" file="meshes/link0.stl" />
    <mesh name="link1" content_type="model/stl" file="meshes/link1.stl" />
    <mesh name="link2" content_type="model/stl" file="meshes/link2.stl" />
    <mesh name="link3" content_type="model/stl" file="meshes/link3.stl" />
    <mesh name="link4" content_type="model/stl" file="meshes/link4.stl" />
    <mesh name="link5" content_type="model/stl" file="meshes/link5.stl" />
    <mesh name="link6" content_type="model/stl" file="meshes/link6.stl" />
    <mesh name="link7" content_type="model/stl" file="meshes/link7.stl" />
    <mesh name="hand" content_type="model/stl" file="meshes/hand.stl" />
  </asset>
  <worldbody>
    <body name="panda_link0" pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0">
      <inertial pos="-0.041018 -0.00014 0.049974" quat="0.006304742250265338 0.7512445646566475 0.007417744420410821 0.6599521432397345" mass="0.629769" diaginertia="0.004304650123430994 0.0038798390919025367 0.0031305107846664564" />
      <geom type="mesh" mesh="link0" contype="0" conaffinity="0" />
      <body name="panda_link1" pos="0.0 0.0 0.333" quat="1.0 0.0 0.0 0.0">
        <inertial pos="0.003875 0.002081 -0.04762" quat="0.7115491548439588 0.0063437712335342065 -0.013112389998375933 0.7024853180216057" mass="4.970684" diaginertia="0.7071370144883009 0.7034354292338564 0.00852455627784294" />
        <joint name="panda_joint1" pos="0 0 0" axis="0 0 1" range="-2.8973 2.8973" actuatorfrcrange="-87 87" damping="0.003" armature="0.1" />
        <geom type="mesh" mesh="link1" contype="0" conaffinity="0" />
        <body name="panda_link2" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0" pos="0.0 0.0 0.0">
          <inertial pos="-0.003141 -0.02872 0.003495" quat="-0.16817480155429798 0.8283658778649345 -0.12287755442070392 0.5200272253746144" mass="0.646926" diaginertia="0.03103264256517663 0.02830010693683385 0.0027342504979895274" />
          <joint name="panda_joint2" pos="0 0 0" axis="0 0 1" range="-1.7628 1.7628" actuatorfrcrange="-87 87" damping="0.003" armature="0.1" />
          <geom type="mesh" mesh="link2" contype="0" conaffinity="0" />
          <body name="panda_link3" pos="0.0 -0.316 0.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
            <inertial pos="0.027518 0.039252 -0.066502" quat="0.6627687684234549 -0.006783314734544799 0.25205316921967597 0.7050962672784391" mass="3.228604" diaginertia="0.04150138828861061 0.041479257270665607 0.0012463544407238245" />
            <joint name="panda_joint3" pos="0 0 0" axis="0 0 1" range="-2.8973 2.8973" actuatorfrcrange="-87 87" damping="0.003" armature="0.1" />
            <geom type="mesh" mesh="link3" contype="0" conaffinity="0" />
            <body name="panda_link4" pos="0.0825 0.0 0.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
              <inertial pos="-0.05317 0.104419 0.027454" quat="0.6505803874881221 0.5298216601916185 -0.0962034215397457 0.5355175715993369" mass="3.587895" diaginertia="0.03495964042412706 0.028148276242039156 0.010620083333833793" />
              <joint name="panda_joint4" pos="0 0 0" axis="0 0 1" range="-3.0718 -0.0698" actuatorfrcrange="-87 87" damping="0.003" armature="0.1" />
              <geom type="mesh" mesh="link4" contype="0" conaffinity="0" />
              <body name="panda_link5" pos="-0.0825 0.384 0.0" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0">
                <inertial pos="-0.011953 0.041065 -0.038437" quat="0.9873132613697035 -0.012195351287934265 0.0719186669438179 -0.1410372386127408" mass="1.225946" diaginertia="0.036762538266730406 0.028853091260661545 0.008034370472607986" />
                <joint name="panda_joint5" pos="0 0 0" axis="0 0 1" range="-2.8973 2.8973" actuatorfrcrange="-12 12" damping="0.003" armature="0.05" />
                <geom type="mesh" mesh="link5" contype="0" conaffinity="0" />
                <body name="panda_link6" quat="0.7071067811865476 0.7071067811865475 0.0 0.0" pos="0.0 0.0 0.0">
                  <inertial pos="0.060149 -0.014117 -0.010517" quat="0.10107538124240018 0.5933199069415573 0.028722697180501022 0.7980791076079152" mass="1.666555" diaginertia="0.005842761226567758 0.004310373704197247 0.001597865069234999" />
                  <joint name="panda_joint6" pos="0 0 0" axis="0 0 1" range="-0.0175 3.7525" actuatorfrcrange="-12 12" damping="0.003" armature="0.05" />
                  <geom type="mesh" mesh="link6" contype="0" conaffinity="0" />
                  <body name="panda_link7" pos="0.088 0.0 0.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
                    <inertial pos="0.010517 -0.004252 0.061597" quat="0.9929385217915908 -0.07620412050311047 0.07335952004856763 -0.05370665488486283" mass="0.735522" diaginertia="0.012734492874724473 0.01010547714435622 0.004518029980919309" />
                    <joint name="panda_joint7" pos="0 0 0" axis="0 0 1" range="-2.8973 2.8973" actuatorfrcrange="-12 12" damping="0.003" armature="0.05" />
                    <geom type="mesh" mesh="link7" contype="0" conaffinity="0" />
                    <body name="panda_link8" pos="0.0 0.0 0.107" quat="1.0 0.0 0.0 0.0">
                      <inertial pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0" mass="0.0" diaginertia="0.0 0.0 0.0" />
                      <body name="panda_hand" quat="0.9238795325112867 0.0 0.0 -0.3826834323650898" pos="0.0 0.0 0.0">
                        <inertial pos="-0.01 0.0 0.03" quat="0.5000000000000007 0.5000000000000007 0.5000000000000007 0.5000000000000007" mass="0.73" diaginertia="0.0025 0.0017 0.001" />
                        <geom type="mesh" mesh="hand" contype="0" conaffinity="0" />
                        <body name="panda_hand_tcp" pos="0.0 0.0 0.1034" quat="1.0 0.0 0.0 0.0">
                          <inertial pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0" mass="0.0" diaginertia="0.0 0.0 0.0" />
                        </body>
                        <body name="panda_leftfinger" pos="0.0 0.0 0.0584" quat="1.0 0.0 0.0 0.0">
                          <inertial pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0" mass="0.015" diaginertia="2.3749999999999997e-06 2.3749999999999997e-06 7.5e-07" />
                          <geom size="0.011 0.0075 0.01" pos="0 0.0185 0.011" type="box" contype="0" conaffinity="0" />
                          <geom size="0.011 0.0044 0.0019" pos="0 0.0068 0.0022" type="box" contype="0" conaffinity="0" />
                          <geom size="0.00875 0.0035 0.01175" pos="0 0.0159 0.02835" quat="0.965926 0.258819 0 0" type="box" contype="0" conaffinity="0" />
                          <geom size="0.00875 0.0076 0.00925" pos="0 0.00758 0.04525" type="box" contype="0" conaffinity="0" />
                        </body>
                        <body name="panda_rightfinger" pos="0.0 0.0 0.0584" quat="1.0 0.0 0.0 0.0">
                          <inertial pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0" mass="0.015" diaginertia="2.3749999999999997e-06 2.3749999999999997e-06 7.5e-07" />
                          <geom size="0.011 0.0075 0.01" pos="0 -0.0185 0.011" type="box" contype="0" conaffinity="0" />
                          <geom size="0.011 0.0044 0.0019" pos="0 -0.0068 0.0022" type="box" contype="0" conaffinity="0" />
                          <geom size="0.00875 0.0035 0.01175" pos="0 -0.0159 0.02835" quat="0.965926 -0.258819 0 0" type="box" contype="0" conaffinity="0" />
                          <geom size="0.00875 0.0076 0.00925" pos="0 -0.00758 0.04525" type="box" contype="0" conaffinity="0" />
                        </body>
                      </body>
                      <camera name="eye_in_hand" pos="0.0 0.07 0.03" quat="0.0 1.0 0.0 0.0" fovy="30.878124209898015" />
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <custom>
    <numeric name="dq_max" data="2.175 2.175 2.175 2.175 2.61 2.61 2.61" />
  </custom>
  <actuator>
    <motor name="panda_joint1_torque" joint="panda_joint1" ctrllimited="true" ctrlrange="-87.0 87.0" />
    <motor name="panda_joint2_torque" joint="panda_joint2" ctrllimited="true" ctrlrange="-87.0 87.0" />
    <motor name="panda_joint3_torque" joint="panda_joint3" ctrllimited="true" ctrlrange="-87.0 87.0" />
    <motor name="panda_joint4_torque" joint="panda_joint4" ctrllimited="true" ctrlrange="-87.0 87.0" />
    <motor name="panda_joint5_torque" joint="panda_joint5" ctrllimited="true" ctrlrange="-12.0 12.0" />
    <motor name="panda_joint6_torque" joint="panda_joint6" ctrllimited="true" ctrlrange="-12.0 12.0" />
    <motor name="panda_joint7_torque" joint="panda_joint7" ctrllimited="true" ctrlrange="-12.0 12.0" />
  </actuator>
</mujoco>
