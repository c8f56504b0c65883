<!--
  Fetch pick-and-place with a moving obstacle, written for MuJoCo MJX.

  Kinematics and inertias of the 7-DOF arm and the two slide fingers follow
  Gymnasium-Robotics' envs/assets/fetch/robot.xml (FetchPickAndPlace-v4). What
  differs, and why:
  * The mobile base, torso lift and head are fixed at the pose the reference
    settles in (slides 0.405, 0.48, 0; torso lift 0.00126): their joints carry
    damping of 1e11 / 1e7 there and never move, so here they are not joints.
  * Collision uses primitive geoms (capsules, boxes, a sphere) with zero margin;
    no meshes. contype/conaffinity bits limit contacts to the pairs that matter
    (geoms without bits are visual only):
        geom            contype conaffinity   collides with
        block              1       17         table, floor, gripper, obstacle
        table              1        0         block, gripper
        floor             16        0         block (the gripper cannot reach it:
                                              its 12 box-plane contacts would only
                                              add solver rows)
        palm, fingers      2        1         block, table, obstacle (palm-table
                                              excluded: out of reach, see <contact>)
        arm capsules       4        0         obstacle
        obstacle           8        7         block, gripper, arm
    Contact parameters are then mixed from the geoms as in the reference,
    except for two geoms with priority="1", whose own parameters set those of
    their contacts (benchmarks/RESULTS.md, "Step cost"):
        obstacle   condim 1: frictionless, one constraint row per contact
                   instead of four (a touch of the robot fails the episode
                   anyway; the block is only pushed);
        table      condim 3: the gripper's contacts with it lose the torsional
                   friction (condim 4) that only the grasp needs; block-table
                   contacts keep their parameters.
    (Explicit <pair>s would be finer, but mujoco-mjx 3.3.7 calls jnp.clip with
    a_min= for them, which jax >= 0.10 rejects.)
  * The obstacle (scenario S2) is a mocap body: the env sets its position each
    control step. Scenario S1 parks it far below the floor.
  * The target is a site on a mocap body, so a rendered mjData shows it.
  * Solver options are tuned for MJX speed; the env checks parity with the
    reference (tests/test_parity.py).
-->
<mujoco model="fetch_pick_and_place">
  <compiler angle="radian" autolimits="true"/>

  <!-- timestep x substeps = 0.04 s control step, as the reference (0.002 x 20). -->
  <option timestep="0.005" iterations="4" ls_iterations="8" integrator="implicitfast"
          cone="pyramidal" jacobian="dense">
    <flag eulerdamp="disable"/>
  </option>

  <visual>
    <global offwidth="640" offheight="480"/>
    <quality shadowsize="2048"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.44 0.85 0.56" rgb2="0.46 0.87 0.58"
             width="32" height="32"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.2 0.2" rgb2="0.25 0.25 0.25"
             width="256" height="256"/>
    <material name="floor_mat" texture="grid" texrepeat="8 8"/>
    <material name="table_mat" rgba="0.93 0.93 0.93 1"/>
    <material name="block_mat" rgba="0.2 0.2 0.2 1"/>
    <material name="white" rgba="1 1 1 1" specular="0.4" shininess="0.03"/>
    <material name="blue" rgba="0.086 0.506 0.767 1" specular="0.4" shininess="0.03"/>
    <material name="grey" rgba="0.356 0.361 0.376 1" specular="0.4" shininess="0.03"/>
    <material name="obstacle_mat" rgba="0.95 0.45 0.05 0.9"/>
  </asset>

  <default>
    <geom contype="0" conaffinity="0" margin="0" gap="0"/>
    <default class="fetch">
      <joint armature="1" damping="50" frictionloss="0" stiffness="0"/>
      <geom material="white" solimp="0.99 0.99 0.01" solref="0.01 1"/>
      <default class="arm_collision">
        <geom type="capsule" contype="4" conaffinity="0"/>
      </default>
      <default class="finger">
        <joint type="slide" armature="100" damping="1000" range="0 0.05"
               solimplimit="0.99 0.999 0.01" solreflimit="0.01 1"/>
        <geom type="box" material="grey" condim="4" friction="1 0.05 0.01" contype="2" conaffinity="1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <light name="light0" directional="true" ambient="0.2 0.2 0.2" diffuse="0.8 0.8 0.8"
           specular="0.3 0.3 0.3" castshadow="false" pos="0 0 4" dir="0 0 -1"/>
    <camera name="workspace" mode="fixed" pos="2.65 1.92 1.13" xyaxes="-0.669 0.743 0 -0.180 -0.162 0.970"
            fovy="45"/>
    <geom name="floor" type="plane" pos="0.8 0.75 0" size="0.85 0.7 1" material="floor_mat"
          condim="3" contype="16" conaffinity="0"/>

    <!-- Fixed base, torso and head: the reference's pose, visual only. -->
    <body name="base_link" pos="0.6919 0.7441 0" childclass="fetch">
      <geom name="base_vis" type="cylinder" pos="0 0 0.18" size="0.28 0.18" material="grey"/>
      <geom name="torso_fixed_vis" type="box" pos="-0.09 0 0.62" size="0.1 0.16 0.25"
            material="blue"/>
      <body name="torso_lift_link" pos="-0.0869 0 0.37866">
        <inertial pos="-0.0013 -0.0009 0.2935" quat="0.9993 -0.0006 0.0336 0.0185" mass="10.7796"
                  diaginertia="0.3365 0.3354 0.0943"/>
        <geom name="torso_lift_vis" type="box" pos="-0.02 0 0.45" size="0.1 0.12 0.2"/>
        <geom name="head_vis" type="box" pos="0.12 0 0.68" size="0.1 0.14 0.07" material="blue"/>

        <!-- The arm: link offsets, axes, ranges and inertias of robot.xml. -->
        <body name="shoulder_pan_link" pos="0.1195 0 0.3486">
          <inertial pos="0.0927 -0.0056 0.0564" quat="-0.1364 0.7624 -0.1562 0.613" mass="2.5587"
                    diaginertia="0.009 0.0086 0.0041"/>
          <joint name="shoulder_pan_joint" axis="0 0 1" range="-1.6056 1.6056"/>
          <geom name="shoulder_pan" class="arm_collision" fromto="0 0 0.02 0.117 0 0.06" size="0.06"/>
          <body name="shoulder_lift_link" pos="0.117 0 0.06">
            <inertial pos="0.1432 0.0072 -0.0001" quat="0.4382 0.4382 0.555 0.555" mass="2.6615"
                      diaginertia="0.0116 0.0112 0.0023"/>
            <joint name="shoulder_lift_joint" axis="0 1 0" range="-1.221 1.518"/>
            <geom name="shoulder_lift" class="arm_collision" fromto="0 0 0 0.219 0 0" size="0.055"
                  material="blue"/>
            <body name="upperarm_roll_link" pos="0.219 0 0">
              <inertial pos="0.1165 0.0014 0" quat="-0.0136 0.707 0.0136 0.707" mass="2.3311"
                        diaginertia="0.0047 0.0045 0.0019"/>
              <joint name="upperarm_roll_joint" axis="1 0 0" limited="false"/>
              <geom name="upperarm_roll" class="arm_collision" fromto="0.02 0 0 0.133 0 0" size="0.05"/>
              <body name="elbow_flex_link" pos="0.133 0 0">
                <inertial pos="0.1279 0.0073 0" quat="0.4332 0.4332 0.5589 0.5589" mass="2.1299"
                          diaginertia="0.0086 0.0084 0.002"/>
                <joint name="elbow_flex_joint" axis="0 1 0" range="-2.251 2.251"/>
                <geom name="elbow_flex" class="arm_collision" fromto="0 0 0 0.197 0 0" size="0.05"
                      material="blue"/>
                <body name="forearm_roll_link" pos="0.197 0 0">
                  <inertial pos="0.1097 -0.0266 0" quat="-0.0715 0.7035 0.0715 0.7035"
                            mass="1.6563" diaginertia="0.0035 0.0031 0.0015"/>
                  <joint name="forearm_roll_joint" axis="1 0 0" limited="false" armature="2.7538"
                         damping="3.5247" stiffness="10"/>
                  <geom name="forearm_roll" class="arm_collision" fromto="0.02 0 0 0.1245 0 0"
                        size="0.045"/>
                  <body name="wrist_flex_link" pos="0.1245 0 0">
                    <inertial pos="0.0882 0.0009 -0.0001" quat="0.4895 0.4895 0.5103 0.5103"
                              mass="1.725" diaginertia="0.0042 0.0042 0.0018"/>
                    <joint name="wrist_flex_joint" axis="0 1 0" range="-2.16 2.16"/>
                    <geom name="wrist_flex" class="arm_collision" fromto="0 0 0 0.1385 0 0" size="0.045"
                          material="blue"/>
                    <body name="wrist_roll_link" pos="0.1385 0 0">
                      <inertial pos="0.0095 0.0004 -0.0002" mass="0.1354"
                                diaginertia="0.0001 0.0001 0.0001"/>
                      <joint name="wrist_roll_joint" axis="1 0 0" limited="false"/>
                      <geom name="wrist_roll" class="arm_collision" fromto="0.01 0 0 0.05 0 0"
                            size="0.04"/>
                      <body name="gripper_link" pos="0.1664 0 0">
                        <inertial pos="-0.09 -0.0001 -0.0017" quat="0 0.7071 0 0.7071"
                                  mass="1.5175" diaginertia="0.0024 0.0019 0.0013"/>
                        <!-- Palm: stops short of the fingers (x > -0.04) so a block fits. -->
                        <geom name="palm" type="box" pos="-0.08 0 0" size="0.04 0.055 0.03"
                              material="grey" contype="2" conaffinity="1"/>
                        <body name="r_gripper_finger_link" pos="0 0.0159 0" childclass="finger">
                          <inertial pos="-0.01 0 0" mass="4" diaginertia="0.1 0.1 0.1"/>
                          <joint name="r_gripper_finger_joint" axis="0 1 0"/>
                          <geom name="r_finger" pos="0 -0.008 0" size="0.0385 0.007 0.0135"/>
                        </body>
                        <body name="l_gripper_finger_link" pos="0 -0.0159 0" childclass="finger">
                          <inertial pos="-0.01 0 0" mass="4" diaginertia="0.1 0.1 0.1"/>
                          <joint name="l_gripper_finger_joint" axis="0 -1 0"/>
                          <geom name="l_finger" pos="0 0.008 0" size="0.0385 0.007 0.0135"/>
                        </body>
                        <site name="grip" pos="0.02 0 0" size="0.01" rgba="0 0 0 0"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>

    <body name="table" pos="1.3 0.75 0.2">
      <geom name="table" type="box" size="0.25 0.35 0.2" mass="2000" material="table_mat" contype="1"
            conaffinity="0" condim="3" priority="1"/>
    </body>

    <body name="object0" pos="1.25 0.53 0.425">
      <joint name="object0:joint" type="free" damping="0.01"/>
      <geom name="object0" type="box" size="0.025 0.025 0.025" mass="2" condim="3"
            material="block_mat" contype="1" conaffinity="17"/>
      <site name="object0" size="0.02" rgba="1 0 0 1"/>
    </body>

    <!-- Kinematic bodies: the env writes their positions every control step. -->
    <body name="mocap" mocap="true" pos="1.3419 0.7491 0.5547">
      <geom type="box" size="0.005 0.005 0.005" rgba="0 0.5 0 0.7" group="5"/>
    </body>
    <body name="target" mocap="true" pos="1.3419 0.7491 0.6">
      <site name="target0" size="0.02" rgba="1 0 0 1"/>
    </body>
    <body name="obstacle" mocap="true" pos="1.3 0.75 -1">
      <geom name="obstacle" type="sphere" size="0.03" material="obstacle_mat" contype="8"
            conaffinity="7" condim="1" priority="1"/>
    </body>
  </worldbody>

  <contact>
    <!-- The palm ends 7.85 cm above the fingertips and the weld keeps the
         gripper pointing down: the palm cannot reach the table (it would take a
         tilt of over 70 degrees), so MJX need not test that box-box pair every
         substep (4 contacts, 16 constraint rows). -->
    <exclude body1="gripper_link" body2="table"/>
  </contact>

  <equality>
    <!-- relpose identity: the reference zeroes the weld offset (reset_mocap_welds). -->
    <weld body1="mocap" body2="gripper_link" relpose="0 0 0 1 0 0 0" solimp="0.9 0.95 0.001"
          solref="0.02 1"/>
  </equality>


  <actuator>
    <!-- Order as the reference: left, then right. -->
    <position name="l_gripper_finger_joint" joint="l_gripper_finger_joint" ctrlrange="0 0.2"
              kp="30000"/>
    <position name="r_gripper_finger_joint" joint="r_gripper_finger_joint" ctrlrange="0 0.2"
              kp="30000"/>
  </actuator>
</mujoco>
